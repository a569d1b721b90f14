//! The paper's Couette cell: particles never leak through the rough walls, and the
//! plates' mean normal stresses balance (equal without gravity, differing by the
//! weight per plate area with it). Tolerances: the two-sided 10⁻³ Student-t quantile
//! times the standard error of block means.

mod common;

use common::{run, t_999};
use granflow::job::{Outcome, Status};
use serde_json::{json, Value};

const SIGMA: f64 = 0.004;

/// A small cell: gap 6σ, `n` particles at solid fraction `phi`.
fn cell(n: u64, phi: f64, extra: Value) -> Value {
    let mut spec = json!({
        "scene": {"kind": "couette", "particles": n, "diameter": SIGMA, "density": 2500.0,
                  "solid_fraction": phi, "gap": 6.0 * SIGMA, "wall_spheres_per_side": 8,
                  "shear_rate": 10.0, "temperature": 1e-3},
        "material": {"restitution": {"model": "velocity_dependent", "e0": 0.9}},
        "run": {"until": {"t_star": 20.0}, "seed": 2, "max_wall_seconds": 120}
    });
    merge(&mut spec, &extra);
    spec
}

fn merge(a: &mut Value, b: &Value) {
    if let (Value::Object(a), Value::Object(b)) = (a, b) {
        for (k, v) in b {
            match a.get_mut(k) {
                Some(x) if x.is_object() && v.is_object() => merge(x, v),
                _ => {
                    a.insert(k.clone(), v.clone());
                }
            }
        }
    }
}

fn assert_contained(out: &Outcome) {
    let s = &out.summary;
    let bottom = -0.5 * s.scene.lz;
    // the top plate where the run left it (a load moves it)
    let top = out.final_state.walls.iter().map(|(c, _)| c.z).fold(bottom, f64::max);
    assert_eq!(s.overlap.wall_escapes, 0, "a particle got past a plate");
    assert_eq!(s.overlap.corrections, 0, "max overlap {}", s.overlap.max_relative);
    let reach = 0.5 * SIGMA * (1.0 - 1e-9);
    for r in &out.final_state.positions {
        assert!(r.z >= bottom + reach && r.z <= top - reach, "centre at z = {} beyond the plate planes", r.z);
    }
    assert!(s.energy.residual.abs() < 1e-9, "energy residual {}", s.energy.residual);
}

/// Block means a stress series is cut into for its standard error.
const BLOCKS: usize = 10;

/// Mean difference of two stress series and its standard error from `BLOCKS` block means.
fn block_difference(out: &Outcome, f: impl Fn(&granflow::observe::wall_stress::StressRow) -> f64) -> (f64, f64) {
    let rows: Vec<f64> = out.stress.iter().filter(|r| r.t >= out.summary.averaging.from_t).map(f).collect();
    let blocks = BLOCKS;
    let size = rows.len() / blocks;
    let means: Vec<f64> = rows.chunks(size).take(blocks).map(|c| c.iter().sum::<f64>() / c.len() as f64).collect();
    common::mean_se(&means)
}

#[test]
fn hot_dense_rough_flow_never_leaks() {
    // large jitter opens gaps between hemispheres; hot and fast, rough spheres spin
    for extra in [
        json!({"scene": {"wall_jitter": 1.0, "temperature": 0.5}, "material": {"friction": 0.5}}),
        json!({"scene": {"wall_jitter": 1.0, "temperature": 0.5, "gravity": 9.81, "drive": "top"},
               "material": {"friction": 0.5}}),
    ] {
        let mut spec = cell(500, 0.5, extra);
        spec["run"]["until"] = json!({"events": 3_000_000});
        let out = run(spec);
        assert_eq!(out.summary.status, Status::Succeeded, "{:?}", out.summary.error);
        assert!(out.summary.wall_collisions > 100_000, "only {} wall collisions", out.summary.wall_collisions);
        assert_contained(&out);
    }
}

#[test]
fn plate_stresses_balance_without_gravity() {
    let out = run(cell(500, 0.45, json!({"run": {"until": {"t_star": 60.0}}})));
    assert_eq!(out.summary.status, Status::Succeeded);
    assert_contained(&out);
    let (diff, se) = block_difference(&out, |r| r.p_star_top - r.p_star_bottom);
    let stress = out.summary.stress.as_ref().unwrap();
    eprintln!("P*top − P*bottom = {diff:.3} ± {se:.3} (mean P* {:.2})", stress.top.mean);
    assert!(diff.abs() < t_999(BLOCKS) * se, "{diff} ± {se}");
    assert_eq!(stress.weight_star, 0.0);
}

#[test]
fn plate_stresses_differ_by_the_weight_with_gravity() {
    // a bed kept fluid by both plates; the TC model with t_c of the order of glass's
    // Hertz contact time keeps it from collapsing onto the bottom plate
    let out = run(cell(
        500,
        0.45,
        json!({"scene": {"gravity": 2.0, "shear_rate": 20.0}, "material": {"tc": 2e-5}, "run": {"until": {"t_star": 40.0}}}),
    ));
    assert_eq!(out.summary.status, Status::Succeeded, "{:?}", out.summary.error);
    assert_contained(&out);
    let stress = out.summary.stress.as_ref().unwrap();
    let (diff, se) = block_difference(&out, |r| r.p_star_bottom - r.p_star_top);
    eprintln!("P*bottom − P*top = {diff:.3} ± {se:.3}, weight {:.3}", stress.weight_star);
    assert!(stress.weight_star > 0.0);
    assert!((diff - stress.weight_star).abs() < t_999(BLOCKS) * se, "{diff} ± {se} vs {}", stress.weight_star);
    // a real difference, not noise around zero
    assert!(stress.weight_star > t_999(BLOCKS) * se);
}

/// Stiff and extreme inputs end, succeeded or failed with a typed code, never hang
/// and never produce NaN.
#[test]
fn stiff_and_extreme_cases_end_with_a_result() {
    let cases = [
        // 0.465 × (1 + 100/300): the gap 0.62 full with the hemispheres
        json!({"scene": {"solid_fraction": 0.465, "wall_spheres_per_side": 7}}),
        json!({"material": {"restitution": {"model": "constant", "e0": 0.1}}}),
        json!({"material": {"friction": 1.0, "restitution": {"model": "constant", "e0": 0.5}}}),
        json!({"scene": {"shear_rate": 0.25}}),
        json!({"scene": {"shear_rate": 100.0}}),
        // a resting bed: gravity, a slow top plate, almost no agitation
        json!({"scene": {"gravity": 9.81, "drive": "top", "shear_rate": 0.25, "temperature": 1e-8},
               "material": {"restitution": {"model": "constant", "e0": 0.5}}}),
    ];
    for extra in cases {
        let mut spec = cell(300, 0.4, extra.clone());
        spec["run"]["until"] = json!({"t_star": 2.0});
        spec["run"]["max_wall_seconds"] = json!(10.0);
        let out = run(spec);
        let s = &out.summary;
        match s.status {
            Status::Succeeded => {}
            Status::Failed => {
                let code = &s.error.as_ref().unwrap().code;
                assert!(
                    ["inelastic_collapse", "stalled", "max_wall_seconds", "max_events"].contains(&code.as_str()),
                    "{extra}: {code}"
                );
            }
            Status::Canceled => panic!("not canceled"),
        }
        assert!(s.t_star.is_some_and(|t| t <= 2.0 + 1e-9), "{extra}: t* {:?}", s.t_star);
        assert!(s.energy.translational.is_finite() && s.energy.residual.is_finite(), "{extra}");
        assert!(out.final_state.positions.iter().all(|r| r.iter().all(|x| x.is_finite())));
        eprintln!("{extra}: {:?} {:?} after {} events", s.status, s.error.as_ref().map(|e| &e.code), s.events);
    }
}

/// The paper's figs. 2–3 start: an fcc slab in Z* ∈ [0.01, 0.19] with fluid around
/// it. Q6 of the slab's bonds at t* = 0 is the fcc value (0.5745, REFERENCES.md) up
/// to the bonds to the fluid at its faces; shear then melts it (fig. 7).
#[test]
fn layered_start_has_a_crystal_slab_that_shear_melts() {
    let out = run(json!({
        "scene": {"kind": "couette", "solid_fraction": 0.5, "shear_rate": 6.0,
                  "initial": {"kind": "layered", "solid_z_star": [0.01, 0.19]}},
        "material": {"restitution": {"model": "velocity_dependent", "e0": 0.84}},
        "run": {"until": {"t_star": 3.0}},
        "observe": {"q6": {"every_t_star": 0.5, "z_star": [0.01, 0.19]}, "profiles": {"every_t_star": 0.5, "bins": 41}}
    }));
    assert_eq!(out.summary.status, Status::Succeeded);
    assert_contained(&out);
    let q6 = out.summary.q6.unwrap();
    let (start, end) = (q6.initial.unwrap(), q6.last.unwrap());
    eprintln!("Q6 {start:.4} -> {end:.4}, random reference {:.4}", q6.random_reference.unwrap());
    assert!((start - 0.5745).abs() < 0.01, "Q6 at t* = 0: {start}");
    assert!(end < start - 0.05, "no melting: {start} -> {end}");
    assert!(end > 10.0 * q6.random_reference.unwrap(), "melted to random bonds already");
    // the mean profile holds every sphere's volume: Σ φ_k h = N (π σ³/6) / (Lx Ly)
    let d = &out.summary.scene;
    let h = d.lz / 41.0;
    let solid: f64 = out.profile_mean.iter().map(|r| r.solid_fraction * h).sum();
    let expect = d.particles as f64 * std::f64::consts::PI * SIGMA.powi(3) / 6.0 / (d.lx * d.ly);
    assert!((solid / expect - 1.0).abs() < 1e-9, "{solid} vs {expect}");
    // at t* = 0 the Q6 profile shows the crystal: each layer of centres inside the
    // slab has the shell of the (stretched, see scene::fcc_slab) fcc crystal, and
    // the 1 mm layers between its close-packed planes hold no centre, so they have
    // neither a velocity nor a Q6
    let start: Vec<_> = out.profiles.iter().filter(|r| r.t_star == 0.0 && r.z_star > 0.03 && r.z_star < 0.17).collect();
    assert!(start.iter().filter(|r| r.vx_star.is_none()).count() >= 5, "{start:?}");
    for r in start.iter().filter(|r| r.vx_star.is_some()) {
        let q6 = r.q6.expect("a layer with centres has bonds");
        assert!((q6 - 0.5745).abs() < 0.01, "Q6 of the layer at Z* = {}: {q6}", r.z_star);
    }
    assert!(start.iter().all(|r| r.vx_star.is_some() == r.q6.is_some()));
    // and the plates move at V* = ±1: the streamwise velocity stays within them
    assert!(out.profile_mean.iter().all(|r| r.vx_star.map_or(true, |v| v.abs() <= 1.0 + 1e-9)));
}

/// Load control (paper fig. 12): the top plate floats on the particles under a
/// constant load W, so in steady state both plates carry W/A. Holding the spring
/// force over an update interval misses k (U − u) Δt²/2 per interval, a total of
/// k Δt ∫|U − u| dt / 2: first order in the interval. Halving it gives an order
/// log2(error ratio) of 1 when the mean slip |U − u| stays the same; it grows a
/// little at the finer interval (by 1.05–1.35× in four runs, cells and lists, seeds
/// 2 and 3: orders 0.57–0.93), so the order must lie within 1 ± 0.5, which tells
/// first order from none (0) and second (2).
#[test]
fn constant_load_sets_the_normal_stress() {
    let loaded = |update: f64| {
        run(cell(
            500,
            0.45,
            json!({"scene": {"drive": "top", "load": {"force": 0.06, "update_t_star": update}},
                   "run": {"until": {"t_star": 40.0}}}),
        ))
    };
    let out = loaded(0.002);
    assert_eq!(out.summary.status, Status::Succeeded, "{:?}", out.summary.error);
    assert_contained(&out);
    let load = out.summary.load.unwrap();
    let (top, top_se) = block_difference(&out, |r| r.p_star_top - load.imposed_p_star);
    let (bottom, bottom_se) = block_difference(&out, |r| r.p_star_bottom - load.imposed_p_star);
    eprintln!(
        "P*top − W/A = {top:.3} ± {top_se:.3}, P*bottom − W/A = {bottom:.3} ± {bottom_se:.3} (W/A = {:.3}); gap {:.5} m in [{:.5}, {:.5}]",
        load.imposed_p_star, load.mean_gap, load.gap_min, load.gap_max
    );
    assert!(top.abs() < t_999(BLOCKS) * top_se + 1e-3 * load.imposed_p_star, "{top} ± {top_se}");
    assert!(bottom.abs() < t_999(BLOCKS) * bottom_se + 1e-3 * load.imposed_p_star, "{bottom} ± {bottom_se}");
    assert!(load.gap_max > load.gap_min, "the plate never moved");
    let finer = loaded(0.001).summary.load.unwrap();
    let ratio = finer.spring_impulse_error / load.spring_impulse_error;
    eprintln!(
        "spring impulse error {:.2e} -> {:.2e} at half the interval",
        load.spring_impulse_error, finer.spring_impulse_error
    );
    let order = -ratio.log2();
    assert!((order - 1.0).abs() < 0.5, "error ratio {ratio}: order {order}");
}

/// A load of P* ≈ 3·10³ (the paper's 400 N on its plate is 1.0·10⁵) through a plate
/// updated every Δt* = 0.002, the old default: in one interval the plate falls
/// further than the gaps between the particles, their impulses, held to the
/// interval's end, throw it about (the displacement they would have made is 40 mm
/// per update when written) and the run fails (`stalled`; the paper's 400 N from
/// its ordered start failed with `plate_out_of_range`). The default interval follows
/// from W/M and keeps the plate's fall per interval to 10⁻³ σ: the same load runs
/// to the end with the plate in range. (Measured in this cell: at 60 N, P* ≈ 10⁴,
/// the plate is thrown off its grid at either interval, at t* = 0.11 and 0.26: the
/// held plate velocity is the limit there.)
#[test]
fn a_large_load_runs_at_the_default_update_interval() {
    let loaded = |update: Option<f64>, seconds: f64| {
        let mut load = json!({"force": 20.0});
        if let Some(u) = update {
            load["update_t_star"] = json!(u);
        }
        let run_spec = json!({"until": {"t_star": 0.5}, "max_wall_seconds": seconds});
        run(cell(500, 0.45, json!({"scene": {"drive": "top", "load": load}, "run": run_spec})))
    };
    let coarse = loaded(Some(0.002), 10.0);
    let out = loaded(None, 120.0);
    assert_eq!(coarse.summary.status, Status::Failed);
    assert_eq!(out.summary.status, Status::Succeeded, "{:?}", out.summary.error);
    assert_contained(&out);
    let (fine, coarse) = (out.summary.load.unwrap(), coarse.summary.load.unwrap());
    assert!(fine.imposed_p_star > 3e3, "{}", fine.imposed_p_star);
    assert!(fine.gap_min > 0.5 * fine.gap_max, "the plate fell through: {fine:?}");
    // the coarse run ends where its wall time or its freezing stops it, so its
    // updates vary with the machine's load: 19.4 times the fine run's per update on a
    // loaded machine (over 20 on an idle one), an order of magnitude in any case
    let per_update = |l: &granflow::job::LoadSummary| l.delayed_displacement / l.updates as f64;
    assert!(per_update(&coarse) > 10.0 * per_update(&fine), "{coarse:?} against {fine:?}");
}

/// The final state of a loaded run holds the top plate where the load left it (not
/// where the spec put it), and a restart from it goes on with that plate: it starts
/// at the gap the first run ended at, and nothing leaks or overlaps. A fixed-gap
/// restart of that state is refused with the gap named.
#[test]
fn a_loaded_plate_is_written_where_it_went_and_a_restart_goes_on_from_there() {
    let spec =
        cell(500, 0.45, json!({"scene": {"drive": "top", "load": {"force": 0.06}}, "run": {"until": {"t_star": 5.0}}}));
    let first = run(spec.clone());
    assert_eq!(first.summary.status, Status::Succeeded, "{:?}", first.summary.error);
    let lz = first.summary.scene.lz;
    let load = first.summary.load.unwrap();
    let state = &first.final_state;
    let top: Vec<f64> = state.walls.iter().map(|(r, _)| r.z).filter(|&z| z > 0.0).collect();
    let gap = top[0] + 0.5 * lz;
    assert!(top.iter().all(|&z| z == top[0]), "the top hemispheres are not at one height");
    assert!((gap - lz).abs() > 1e-3 * lz, "the plate is written at the spec's gap {lz}");
    assert!(gap >= load.gap_min && gap <= load.gap_max, "{gap} outside [{}, {}]", load.gap_min, load.gap_max);
    // a restart from that state starts its plate there
    let mut again = spec.clone();
    again["scene"]["initial"] = json!({"kind": "restart", "path": "first/final_state.xyz"});
    again["run"]["until"] = json!({"t_star": 0.5});
    let spec_again = granflow::spec::JobSpec::from_json(&again.to_string()).unwrap();
    let capacity = granflow::spec::Capacity::default();
    let second =
        granflow::job::run(&spec_again, capacity, Some(state), &mut |_| granflow::job::Control::Continue).unwrap();
    assert_eq!(second.summary.status, Status::Succeeded, "{:?}", second.summary.error);
    let next = second.summary.load.unwrap();
    assert!(next.gap_min <= gap && gap <= next.gap_max, "{gap} outside [{}, {}]", next.gap_min, next.gap_max);
    assert!((next.mean_gap - gap).abs() < 0.1 * SIGMA, "the restarted plate went to {}", next.mean_gap);
    assert_contained(&second);
    // without the load the same state does not fit the spec's gap
    let mut fixed = again.clone();
    fixed["scene"]["drive"] = json!("both");
    fixed["scene"].as_object_mut().unwrap().remove("load");
    let fixed = granflow::spec::JobSpec::from_json(&fixed.to_string()).unwrap();
    let refused = granflow::job::run(&fixed, capacity, Some(state), &mut |_| granflow::job::Control::Continue);
    let Err(error) = refused else { panic!("a fixed-gap restart of a moved plate ran") };
    let message = format!("{error:?}");
    assert!(message.contains("scene.gap"), "{message}");
}

/// A stress transducer (paper section 3.1: the experiments measured on a small
/// transducer). One covering the whole plate, on plates whose regular array of
/// hemispheres is under √(3/2) σ apart (no particle reaches the plane between them),
/// is the plate itself: the same series bin by bin. One of 2.5 σ measures the same mean stress as the plate
/// (within 4 standard errors of block means) with larger fluctuations, from fewer
/// impacts per bin.
#[test]
fn a_transducer_measures_the_plate_stress_on_its_hemispheres() {
    let plates = json!({"wall_jitter": 0.0, "wall_spheres_per_side": 9});
    let whole = run(cell(500, 0.45, json!({"scene": plates, "observe": {"transducer_diameter": 1.0}})));
    assert_eq!(whole.summary.status, Status::Succeeded);
    let t = whole.summary.transducer.as_ref().unwrap();
    assert_eq!(t.hemispheres, [81, 81]);
    assert_eq!(whole.transducer.len(), whole.stress.len());
    for (a, b) in whole.transducer.iter().zip(&whole.stress) {
        assert!((a.p_star_top - b.p_star_top).abs() <= 1e-12 * b.p_star_top.abs(), "{a:?} vs {b:?}");
        assert!((a.p_star_bottom - b.p_star_bottom).abs() <= 1e-12 * b.p_star_bottom.abs(), "{a:?} vs {b:?}");
    }
    let small = run(cell(500, 0.45, json!({"observe": {"transducer_diameter": 2.5 * SIGMA}})));
    let t = small.summary.transducer.as_ref().unwrap();
    assert!(t.hemispheres.iter().all(|&n| (2..=12).contains(&n)), "{:?}", t.hemispheres);
    // each plate's transducer over its own hemispheres' share of the area
    let plates = small.summary.stress.as_ref().unwrap();
    let from = small.summary.averaging.from_t;
    type Side = fn(&granflow::observe::wall_stress::StressRow) -> f64;
    let top: Side = |r| r.p_star_top;
    let bottom: Side = |r| r.p_star_bottom;
    for (name, side, plate, transducer) in
        [("top", top, &plates.top, &t.top), ("bottom", bottom, &plates.bottom, &t.bottom)]
    {
        let rows: Vec<f64> = small.transducer.iter().filter(|r| r.t >= from).map(side).collect();
        let blocks: Vec<f64> =
            rows.chunks(rows.len() / 10).take(10).map(|c| c.iter().sum::<f64>() / c.len() as f64).collect();
        let (mean, se) = common::mean_se(&blocks);
        eprintln!(
            "{name}: transducer {mean:.3} ± {se:.3}, plate {:.3}; std {:.3} vs {:.3}",
            plate.mean, transducer.std, plate.std
        );
        assert!((mean - plate.mean).abs() < t_999(blocks.len()) * se, "{name}: {mean} ± {se} vs {}", plate.mean);
        assert!(transducer.std > 1.5 * plate.std, "{name}: {} vs {}", transducer.std, plate.std);
    }
}

/// The plates' own μ (`material.wall_friction`): set to the spheres' μ it is the
/// default, to the bit; smooth spheres between rough plates spin, but only from the
/// plates (no pair collision sticks) and the energy balance still closes; with both
/// smooth, nothing spins.
#[test]
fn friction_on_the_plates_alone_spins_smooth_spheres() {
    let short = |material: Value| cell(500, 0.45, json!({"material": material, "run": {"until": {"t_star": 10.0}}}));
    let one = run(short(json!({"friction": 0.41})));
    let same = run(short(json!({"friction": 0.41, "wall_friction": 0.41})));
    assert_eq!(one.final_state.positions, same.final_state.positions);
    assert_eq!(one.final_state.spins, same.final_state.spins);

    let plates = run(short(json!({"friction": 0.0, "wall_friction": 0.41})));
    assert_eq!(plates.summary.status, Status::Succeeded, "{:?}", plates.summary.error);
    assert_contained(&plates);
    let spin = plates.summary.rotational_ratio.expect("rough plates make spins");
    assert!(spin > 1e-3, "rotational over translational {spin}");
    assert_eq!(plates.summary.sticking_fraction, Some(0.0), "a smooth pair never sticks");
    assert_ne!(plates.final_state.positions, run(short(json!({"friction": 0.0}))).final_state.positions);

    let smooth = run(short(json!({"friction": 0.0, "wall_friction": 0.0})));
    assert!(smooth.final_state.spins.iter().all(|w| w.norm() == 0.0));
}
