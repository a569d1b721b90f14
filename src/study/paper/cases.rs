//! The paper study's cases: the base specs of `examples/paper/`, each case one of
//! them changed in a few fields, and the shrink of `--quick`.

use crate::spec::{InitialSpec, JobSpec, Until};
use crate::study::{Case, StudyError};
use serde_json::{json, Value};

/// The cases' base specs (`examples/paper/`); each case is one of them changed in a
/// few fields (`cases`).
const ORDER: &str = include_str!("../../../examples/paper/order.json");
const CENTRAL: &str = include_str!("../../../examples/paper/central.json");
const FIG6: &str = include_str!("../../../examples/paper/fig6.json");
const LAYERED: &str = include_str!("../../../examples/paper/layered.json");
const GRAVITY_SMOOTH: &str = include_str!("../../../examples/paper/fig10-gravity-smooth.json");
const GRAVITY_ROUGH: &str = include_str!("../../../examples/paper/fig11-gravity-rough.json");
const LOAD: &str = include_str!("../../../examples/paper/fig12-load-400N.json");
const LOAD_LIGHT: &str = include_str!("../../../examples/paper/probe-load-0.1N.json");

/// Independent ordering runs (seed, and with it the hemisphere draw and the random
/// start), `order-r1` … .
pub(super) const REPLICAS: u64 = 4;
/// The central test restarts from the crystals of the first this many.
pub(super) const CENTRAL_REPLICAS: u64 = 3;

/// The materials of the central test: name, e0, μ (the paper's steel after Lun and
/// Bent, glass after Drake).
pub(super) const MATERIALS: [(&str, f64, f64); 4] =
    [("smooth-e0.93", 0.93, 0.0), ("smooth-e0.84", 0.84, 0.0), ("steel", 0.93, 0.123), ("glass", 0.84, 0.41)];

/// The lengths Lx of the sensitivity runs, mm: from the least that holds 20
/// hemispheres of 4 mm (a regular array, no room to perturb it) up.
pub(super) const LENGTHS_MM: [f64; 3] = [80.0, 81.0, 82.0];

/// The diameter of the central test's second transducer, m (its first: 1 cm, the
/// base spec's), run from the first replica's crystal as `area3cm-<material>`.
pub(super) const WIDE_TRANSDUCER: f64 = 0.03;
pub(super) const AREA_PREFIX: &str = "area3cm-";

/// Figs. 6–7's other shear rates (4 s⁻¹ is the central test's).
pub(super) const SHEAR_RATES: [f64; 3] = [0.25, 1.72, 6.0];

/// The start of each case that restarts: its replica's final state.
fn start_path(replica: u64) -> String {
    format!("../../docs/paper/runs/order-r{replica}/final_state.xyz")
}

/// The cases, in the order they run and are reported: the ordering runs (replicas,
/// e0 0.84, the sensitivity to Lx, and a cell 5 % denser than the paper's), the
/// central test from each replica's crystal, the figures' other cases, and the
/// probes of what would melt the crystal. `quick` shrinks every one to a cell of 700
/// particles and a few units of t*, to check the pipeline, not the physics.
pub fn cases(quick: bool) -> Result<Vec<Case>, StudyError> {
    let mut cases = Vec::new();
    let mut add = |name: String, base: &str, patch: Value, adapt: Option<crate::study::Adapt>| {
        cases.push((name, base.to_string(), patch, adapt))
    };
    for r in 1..=REPLICAS {
        add(format!("order-r{r}"), ORDER, json!({"run": {"seed": r}}), None);
    }
    add("order-e0.84".into(), ORDER, json!({"material": {"restitution": {"e0": 0.84}}}), None);
    for lx in LENGTHS_MM {
        // φ over the gap for this Lx with the paper's N, σ and gap
        let phi = 4296.0 * crate::physics::kinetic::sphere_volume(0.004) / ((1e-3 * lx).powi(2) * 0.041);
        add(format!("order-lx{lx:.1}"), ORDER, json!({"scene": {"solid_fraction": phi}}), None);
    }
    add(
        "order-dense".into(),
        ORDER,
        json!({"name": "probe: the ordering run in a cell 5 % denser than the paper's: 0.568 over the whole gap (Lx = 78.6 mm), with 19 x 19 hemispheres so that none overlap",
               "scene": {"solid_fraction": 0.568, "wall_spheres_per_side": 19}}),
        None,
    );
    let slab: Option<crate::study::Adapt> = Some(crate::study::analysis::measure_in_start_crystal);
    for (material, e0, mu) in MATERIALS {
        for r in 1..=CENTRAL_REPLICAS {
            let patch = json!({"scene": {"initial": {"path": start_path(r)}},
                               "material": {"restitution": {"e0": e0}, "friction": mu}});
            add(format!("central-{material}-r{r}"), CENTRAL, patch, slab);
        }
    }
    // the first replica's runs again with a wider transducer: the same bits on the
    // whole plate, a third area for the PDFs
    for (material, e0, mu) in MATERIALS {
        let patch = json!({"scene": {"initial": {"path": start_path(1)}},
                           "material": {"restitution": {"e0": e0}, "friction": mu},
                           "observe": {"transducer_diameter": WIDE_TRANSDUCER}});
        add(format!("{AREA_PREFIX}{material}"), CENTRAL, patch, slab);
    }
    for e0 in [0.93, 0.84] {
        for gamma in SHEAR_RATES {
            let patch = json!({"scene": {"shear_rate": gamma}, "material": {"restitution": {"e0": e0}}});
            add(format!("fig6-gamma{gamma}-e{e0}"), FIG6, patch, slab);
        }
    }
    add("fig10-gravity-smooth".into(), GRAVITY_SMOOTH, json!({}), None);
    add("fig11-gravity-rough".into(), GRAVITY_ROUGH, json!({}), None);
    add("fig12-load-400N".into(), LOAD, json!({}), None);
    add("probe-load-0.1N".into(), LOAD_LIGHT, json!({}), None);
    add("layered".into(), LAYERED, json!({}), None);
    // what would melt the crystal where the paper's rough spheres do not
    for (name, patch) in [
        ("melt-glass-beta0.5", json!({"material": {"restitution": {"e0": 0.84}, "friction": 0.41, "beta0": 0.5}})),
        ("melt-glass-beta-0.5", json!({"material": {"restitution": {"e0": 0.84}, "friction": 0.41, "beta0": -0.5}})),
        ("melt-mu1", json!({"material": {"restitution": {"e0": 0.84}, "friction": 1.0}})),
        ("melt-e0.5", json!({"material": {"restitution": {"e0": 0.5}}})),
        (
            "melt-wall-friction",
            json!({"material": {"restitution": {"e0": 0.84}, "friction": 0.0, "wall_friction": 0.41}}),
        ),
        (
            "melt-sphere-friction",
            json!({"material": {"restitution": {"e0": 0.84}, "friction": 0.41, "wall_friction": 0.0}}),
        ),
        (
            "melt-long-glass",
            json!({"material": {"restitution": {"e0": 0.84}, "friction": 0.41}, "run": {"until": {"t_star": 450.0}}}),
        ),
    ] {
        add(name.into(), CENTRAL, patch, slab);
    }
    cases
        .into_iter()
        .map(|(name, base, patch, adapt)| {
            let mut value: Value = serde_json::from_str(&base)
                .map_err(|e| StudyError::Case { case: name.clone(), message: e.to_string() })?;
            crate::study::merge(&mut value, &patch);
            let mut spec = JobSpec::from_json(&value.to_string())
                .map_err(|e| StudyError::Case { case: name.clone(), message: e.to_string() })?;
            if quick {
                shrink(&mut spec);
            }
            Ok(Case { name, spec, adapt })
        })
        .collect()
}

/// Particles of the reduced cell that `--quick` runs (the pipeline's check in CI).
pub(super) const QUICK_PARTICLES: u64 = 700;

fn shrink(spec: &mut JobSpec) {
    crate::study::smaller_cell(spec, QUICK_PARTICLES);
    let s = &mut spec.scene;
    // the small cell packs no fluid beside a crystal as dense as the full one does
    if let InitialSpec::Layered { .. } = s.initial {
        s.solid_fraction = s.solid_fraction.min(0.45);
    }
    // a bed under gravity or a load is costly per unit t* (it rests in contact)
    let until = match (&s.initial, s.gravity > 0.0 || s.load.is_some()) {
        (InitialSpec::Random, _) => 6.0,
        (_, true) => 0.5,
        (_, false) => 3.0,
    };
    spec.run.until = Some(Until::TStar(until));
    // fewer, thicker layers in the small cell's profiles
    spec.observe.profiles.bins = spec.observe.profiles.bins.min(100);
    // a guard against a hang, with room for a loaded machine (idle, each case takes
    // seconds)
    spec.run.max_wall_seconds = Some(120.0);
}
