//! The paper study, `granflow study paper`: Jalali et al. (2002) run the paper's own
//! way in the paper's cell (independent ordering runs from random, then every
//! figure's case restarted from a replica's crystal; the base specs are
//! `examples/paper/*.json`), and a report, `README.md` with its figures and
//! `statements.json`, that sets each statement of the paper beside ours with an
//! error bar and a computed verdict (`claims`).
//!
//! Error bars: over the replicas where there are several (standard error of their
//! mean), else the standard error of five block means over the second half.

use std::collections::BTreeMap;
use std::path::Path;

mod central;
mod claims;
mod figures_rest;
mod probes;
mod report;
mod start;

use super::analysis::{run_half_t_star, window_signal};
use super::figures::{tick, Mark, Panel, Series, PALETTE};
use super::readback::{read_run, Run};
use super::{Case, Ended, Plan, StudyError};
use crate::observe::{distribution, wavelet};
use crate::scene::Snapshot;
use crate::spec::{InitialSpec, JobSpec, Until};
use crate::store::results::write_atomic;
use report::{markdown, Report};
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

/// The paper study with its report in `out`: its runs go to `out/runs`, its report to
/// `out/README.md`.
pub fn plan(out: &Path, quick: bool) -> Result<Plan, StudyError> {
    Ok(Plan { cases: cases(quick)?, runs: out.join("runs"), report, written: out.join("README.md") })
}

/// The cases, in the order they run and are reported: the ordering runs (replicas,
/// e0 0.84, the sensitivity to Lx, and a cell 5 % denser than the paper's), the
/// central test from each replica's crystal, the figures' other cases, and the
/// probes of what would melt the crystal. `quick` shrinks every one to a cell of 700
/// particles and a few units of t*, to check the pipeline, not the physics.
pub fn cases(quick: bool) -> Result<Vec<Case>, StudyError> {
    let mut cases = Vec::new();
    let mut add = |name: String, base: &str, patch: Value, adapt: Option<super::Adapt>| {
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
    let slab: Option<super::Adapt> = Some(super::analysis::measure_in_start_crystal);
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
            super::merge(&mut value, &patch);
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
    let s = &mut spec.scene;
    let ratio = QUICK_PARTICLES as f64 / s.particles as f64;
    s.particles = QUICK_PARTICLES;
    // as many hemispheres as fit on the smaller plates, and the same load per area
    s.wall_spheres_per_side = None;
    if let Some(load) = &mut s.load {
        load.force *= ratio;
    }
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

/// The stress series of one plate, and its histogram with the two fits.
/// A plate's P* against t* and its PDF, captioned `titles` (each panel its own).
fn stress_panels(run: &Run, top: bool, titles: [&str; 2]) -> [Panel; 2] {
    let plate = if top { "top" } else { "bottom" };
    let series: Vec<(f64, f64)> =
        run.stress.iter().map(|r| (r.t_star, if top { r.p_star_top } else { r.p_star_bottom })).collect();
    let (_, window) = window_signal(run, top);
    [
        Panel::plot(
            format!("{}: P* on the {plate} plate", titles[0]),
            "t*",
            "P*",
            vec![Series::new("", PALETTE[1], Mark::Line, series)],
        ),
        pdf_panel(&window, &format!("{}: PDF of {plate} P*, t* > {}", titles[1], tick(&run_half_t_star(run)))),
    ]
}

/// The histogram of a sample on a log scale, with its Gaussian and exponential fits.
fn pdf_panel(sample: &[f64], caption: &str) -> Panel {
    let bins = ((sample.len() as f64).sqrt().ceil() as usize).clamp(5, 60);
    let hist = distribution::density(sample, bins);
    let mut series = vec![Series::new("histogram", PALETTE[1], Mark::Dots, hist.clone())];
    if let Some(f) = distribution::fit(sample) {
        let (lo, hi) = (hist.first().map_or(0.0, |p| p.0), hist.last().map_or(1.0, |p| p.0));
        let grid: Vec<f64> = (0..=200).map(|k| lo + (hi - lo) * k as f64 / 200.0).collect();
        let g = f.gaussian;
        let gauss = grid
            .iter()
            .map(|&p| {
                (p, (-0.5 * ((p - g.mean) / g.std).powi(2)).exp() / (g.std * (2.0 * std::f64::consts::PI).sqrt()))
            })
            .collect();
        let e = f.exponential;
        let expo =
            grid.iter().filter(|&&p| p >= e.shift).map(|&p| (p, (-(p - e.shift) / e.scale).exp() / e.scale)).collect();
        series.push(Series::new("Gaussian fit", PALETTE[0], Mark::Line, gauss));
        series.push(Series::new("exponential fit", PALETTE[2], Mark::Dashed, expo));
    }
    Panel::log_plot(caption, "P*", "probability density", series)
}

/// Y*–Z* projection of a final state (the paper's figs. 3a, 10a, 11a).
fn projection_panel(state: &Snapshot, caption: &str) -> Panel {
    let lx = state.lengths[0];
    let grains = state.positions.iter().map(|r| (r.y / lx, r.z / lx)).collect();
    let walls = state.walls.iter().map(|(r, _)| (r.y / lx, r.z / lx)).collect();
    Panel::plot(
        caption,
        "Y*",
        "Z*",
        vec![
            Series::new("grains", PALETTE[1], Mark::Dots, grains),
            Series::new("hemispheres", PALETTE[6], Mark::Dots, walls),
        ],
    )
}

type Column = fn(&crate::job::ProfileRow) -> Option<f64>;

/// One profile column against Z*, for several runs.
fn profile_panel(caption: &str, name: &str, value: Column, curves: &[(&str, Vec<crate::job::ProfileRow>)]) -> Panel {
    let series = curves
        .iter()
        .enumerate()
        .map(|(k, (label, rows))| {
            let points = rows.iter().filter_map(|r| Some((value(r)?, r.z_star))).collect();
            Series::new(*label, PALETTE[k % PALETTE.len()], Mark::Line, points)
        })
        .collect();
    Panel::plot(caption, name, "Z*", series)
}

/// Wavelet modulus of a centred signal sampled every `dt` t*, 48 log scales (in t*)
/// from 2 samples to a quarter of its span, and its ridge.
fn scalogram(times: &[f64], signal: &[f64], dt: f64, caption: &str) -> (Panel, Vec<f64>) {
    let mean = signal.iter().sum::<f64>() / signal.len().max(1) as f64;
    let centred: Vec<f64> = signal.iter().map(|x| x - mean).collect();
    let span = signal.len() as f64 * dt;
    let scales = wavelet::log_scales(2.0 * dt, (0.25 * span).max(4.0 * dt), 48);
    let modulus = wavelet::modulus(&centred, dt, &scales);
    let ridge = wavelet::ridge(&modulus, &scales);
    (Panel::Scalogram { caption: caption.into(), unit: "t*".into(), times: times.to_vec(), scales, modulus }, ridge)
}

/// Writes the report of the runs in `runs` into `out`: `README.md`, `figures/` and
/// `statements.json` (the table of the paper's statements beside ours, as data).
pub fn report(runs_dir: &Path, out: &Path, ended: &Ended, quick: bool) -> Result<(), StudyError> {
    // only the runs of this study's specs: a folder left by an earlier spec is stale
    let mut runs = BTreeMap::new();
    for (case, ended) in cases(quick)?.into_iter().zip(ended) {
        if let (Ok(_), Ok(run)) = (ended, read_run(&runs_dir.join(&case.name))) {
            runs.insert(case.name, run);
        }
    }
    let mut r = Report::new(&runs);
    start::cell(&mut r)?;
    start::start(&mut r)?;
    central::section(&mut r)?;
    figures_rest::shear_rates(&mut r)?;
    figures_rest::periodicity(&mut r)?;
    figures_rest::gravity(&mut r)?;
    figures_rest::load(&mut r)?;
    figures_rest::free_times(&mut r)?;
    probes::all(&mut r);
    let figures = out.join("figures");
    std::fs::create_dir_all(&figures).map_err(super::io(&figures))?;
    for (file, _, png) in &r.figures {
        write_atomic(&figures, file, png).map_err(super::io(&figures))?;
    }
    let statements = serde_json::to_vec_pretty(&r.claims)
        .map_err(|e| StudyError::Figure { figure: "statements.json".into(), message: e.to_string() })?;
    write_atomic(out, "statements.json", &statements).map_err(super::io(out))?;
    let text = markdown(&r, ended, quick, out);
    write_atomic(out, "README.md", text.as_bytes()).map_err(super::io(out))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every case parses; the starts start from random, the others from a replica's
    /// final state (or, the constructed start, from its own crystal).
    #[test]
    fn every_case_parses_and_starts_where_it_should() {
        for quick in [false, true] {
            let cases = cases(quick).unwrap();
            let names: Vec<&str> = cases.iter().map(|c| c.name.as_str()).collect();
            let mut unique = names.clone();
            unique.sort_unstable();
            unique.dedup();
            assert_eq!(unique.len(), names.len(), "a name twice");
            for case in &cases {
                let from = case.starts_from();
                if case.name.starts_with("order") || case.name == "layered" {
                    assert_eq!(from, None, "{}", case.name);
                } else {
                    assert!(from.as_deref().is_some_and(|f| f.starts_with("order-r")), "{}: {from:?}", case.name);
                }
            }
            let central = cases.iter().filter(|c| c.name.starts_with("central-")).count();
            assert_eq!(central as u64, MATERIALS.len() as u64 * CENTRAL_REPLICAS);
        }
    }

    #[test]
    fn the_sawtooth_steps_its_period() {
        let (t, x, dt) = figures_rest::sawtooth();
        let (_, ridge) = scalogram(&t, &x, dt, "");
        let early = ridge[200..800].iter().sum::<f64>() / 600.0;
        let late = ridge[1200..1800].iter().sum::<f64>() / 600.0;
        // the ridge scale follows the period: a ∝ 1/f
        assert!((early - wavelet::ridge_scale(1.0 / 0.4)).abs() / early < 0.1, "{early}");
        assert!((late / early - 1.4).abs() < 0.1, "{late} / {early}");
    }
}
