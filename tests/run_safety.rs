//! Safety valves, initial states, reproducibility and input validation: every run
//! ends (succeeded, or failed with a typed code), never hangs, never produces NaN.

mod common;

use common::{run, spec, UNIT_DENSITY};
use granflow::job::{Control, Status};
use granflow::scene;
use granflow::spec::Capacity;
use rand::SeedableRng;
use serde_json::json;

fn box_spec(phi: f64, n: u64, e0: f64, until: serde_json::Value) -> serde_json::Value {
    json!({
        "scene": {"kind": "box", "particles": n, "diameter": 1.0, "density": UNIT_DENSITY,
                  "solid_fraction": phi, "temperature": 1.0},
        "material": {"restitution": {"model": "constant", "e0": e0}},
        "run": {"until": until, "seed": 3}
    })
}

#[test]
fn inelastic_collapse_is_a_typed_failure_and_tc_prevents_it() {
    let mut s = box_spec(0.3, 1000, 0.1, json!({"collisions_per_particle": 2000}));
    s["run"]["max_wall_seconds"] = json!(60.0);
    let out = run(s.clone());
    assert_eq!(out.summary.status, Status::Failed);
    assert_eq!(out.summary.error.as_ref().unwrap().code, "inelastic_collapse");
    assert!(out.summary.energy.translational.is_finite());

    s["material"]["tc"] = json!(1e-4);
    let out = run(s);
    assert_eq!(out.summary.status, Status::Succeeded, "{:?}", out.summary.error);
    assert!(out.summary.energy.translational.is_finite() && out.summary.energy.translational > 0.0);
    assert!(out.summary.energy.residual.abs() < 1e-9);
}

#[test]
fn event_and_wall_time_limits_end_the_run() {
    let mut s = box_spec(0.3, 1000, 1.0, json!({"events": 100_000_000u64}));
    s["run"]["max_events"] = json!(50_000);
    let out = run(s.clone());
    assert_eq!(out.summary.status, Status::Failed);
    assert_eq!(out.summary.error.as_ref().unwrap().code, "max_events");
    assert!(out.summary.events >= 50_000 && out.summary.events < 60_000);

    s["run"]["max_events"] = json!(null);
    s["run"]["max_wall_seconds"] = json!(0.2);
    let out = run(s);
    assert_eq!(out.summary.error.as_ref().unwrap().code, "max_wall_seconds");
    // stopped by the limit, well before its end (no wall-clock bound: CI may be loaded)
    assert!(out.summary.events > 0 && out.summary.events < 100_000_000);
    assert!(!out.series.is_empty(), "the series up to the stop is kept");
}

#[test]
fn dense_random_starts_have_no_overlaps() {
    for phi in [0.55, 0.6, 0.62] {
        let s = spec(box_spec(phi, 1000, 1.0, json!({"events": 1})));
        let sc = scene::build(&s, Capacity::default(), None).expect("packs");
        let l = sc.derived.lx;
        let mut closest = f64::INFINITY;
        for (i, a) in sc.positions.iter().enumerate() {
            for b in &sc.positions[i + 1..] {
                let mut d = b - a;
                for k in 0..3 {
                    d[k] -= l * (d[k] / l).round();
                }
                closest = closest.min(d.norm());
            }
        }
        assert!(closest >= 1.0, "phi {phi}: closest pair at {closest}");
        let reached = sc.positions.len() as f64 * std::f64::consts::PI / 6.0 / l.powi(3);
        assert!((reached - phi).abs() < 1e-12);
    }
}

#[test]
fn maxwellian_start_has_zero_momentum_and_the_requested_variance() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let v = scene::init::maxwellian(5000, 0.37, &mut rng);
    let p: granflow::physics::Vec3 = v.iter().sum();
    assert!(p.norm() < 1e-11);
    let var = v.iter().map(|x| x.norm_squared()).sum::<f64>() / (3.0 * 5000.0);
    assert!((var - 0.37).abs() < 1e-14);
    // Gaussian: kurtosis of one component is 3 within its sampling error (√(96/n) ≈ 0.14)
    let m4 = v.iter().map(|x| x.x.powi(4)).sum::<f64>() / 5000.0;
    let m2 = v.iter().map(|x| x.x.powi(2)).sum::<f64>() / 5000.0;
    assert!((m4 / (m2 * m2) - 3.0).abs() < 0.5);
}

#[test]
fn same_spec_and_seed_give_the_same_bits() {
    let s = json!({
        "scene": {"kind": "lees_edwards", "particles": 500, "diameter": 0.004, "density": 2500.0,
                  "solid_fraction": 0.4, "temperature": 1e-4, "shear_rate": 4.0},
        "material": {"restitution": {"model": "velocity_dependent", "e0": 0.84}, "friction": 0.41},
        "run": {"until": {"t_star": 2.0}, "seed": 42}
    });
    let (a, b) = (run(s.clone()), run(s.clone()));
    assert_eq!(a.final_state, b.final_state);
    assert_eq!(a.summary.collisions, b.summary.collisions);
    assert_eq!(a.summary.stress_tensor, b.summary.stress_tensor);
    let mut other = s;
    other["run"]["seed"] = json!(43);
    assert_ne!(run(other).final_state.positions, a.final_state.positions);
}

/// Strong shear (image speed 10× the thermal speed) across the sliding faces: a
/// missed collision would show as an overlap correction.
#[test]
fn strong_shear_misses_no_collision() {
    let out = run(json!({
        "scene": {"kind": "lees_edwards", "particles": 1000, "diameter": 1.0, "density": UNIT_DENSITY,
                  "solid_fraction": 0.45, "temperature": 1.0, "shear_rate": 10.0},
        "material": {"restitution": {"model": "constant", "e0": 0.7}},
        "run": {"until": {"t_star": 10.0}, "seed": 5}
    }));
    let s = &out.summary;
    assert_eq!(s.status, Status::Succeeded);
    assert_eq!(s.overlap.corrections, 0, "max overlap {}", s.overlap.max_relative);
    assert!(s.overlap.max_relative < 1e-10);
    assert!(s.energy.residual.abs() < 1e-10);
}

#[test]
fn validation_names_every_bad_field() {
    let bad = spec(json!({
        "scene": {"kind": "box", "particles": 0, "diameter": -1.0, "solid_fraction": 0.7},
        "material": {"restitution": {"model": "constant", "e0": 1.5}, "beta0": 2.0, "friction": -0.1},
        "run": {"until": {"t_star": 5.0}}
    }));
    let errors = bad.validate(Capacity { max_particles: 1000, ..Capacity::default() }).unwrap_err();
    let paths: Vec<&str> = errors.iter().map(|e| e.path.as_str()).collect();
    for p in [
        "scene.particles",
        "scene.diameter",
        "scene.solid_fraction",
        "material.restitution.e0",
        "material.beta0",
        "material.friction",
        "run.until.t_star",
    ] {
        assert!(paths.contains(&p), "{p} not reported in {paths:?}");
    }
    let e = errors.iter().find(|e| e.path == "scene.solid_fraction").unwrap();
    assert_eq!(e.value, json!(0.7));
    assert!(e.allowed.contains("0.62"), "{}", e.allowed);
    let too_many = spec(box_spec(0.3, 5000, 1.0, json!({"events": 10})));
    let errors = too_many.validate(Capacity { max_particles: 1000, ..Capacity::default() }).unwrap_err();
    assert_eq!(errors[0].path, "scene.particles");
    assert!(errors[0].allowed.contains("1000"));
}

#[test]
fn unknown_fields_are_rejected() {
    let r: Result<granflow::spec::JobSpec, _> =
        serde_json::from_value(json!({"scene": {"kind": "box", "partcles": 10}}));
    assert!(r.unwrap_err().to_string().contains("partcles"));
}

/// With 3 cells along a periodic axis a pair can meet through the image that was the
/// farther one when it was predicted: such runs failed with overlaps of 0.1–0.5 σ.
/// The box must be 4 cells wide (8 along the sliding direction of Lees–Edwards), of
/// σ for the cells and of (1 + s)σ for neighbour lists, and the error says how many
/// particles make it so.
#[test]
fn boxes_too_narrow_for_the_cell_lists_are_refused_and_the_narrowest_allowed_run_clean() {
    let phi: f64 = 0.3;
    for (kind, search, across) in
        [("box", "cells", 4.04f64), ("box", "lists", 4.04 * 1.5), ("lees_edwards", "cells", 8.08)]
    {
        let needed = (across.powi(3) * phi * 6.0 / std::f64::consts::PI).ceil() as u64;
        let narrow = |n: u64| {
            let mut s = box_spec(phi, n, 1.0, json!({"events": 200_000}));
            s["scene"]["kind"] = json!(kind);
            s["run"]["search"] = json!(search);
            if search == "lists" {
                s["run"]["shell"] = json!(0.5);
            }
            if kind == "lees_edwards" {
                s["scene"]["shear_rate"] = json!(2.0);
            }
            s
        };
        let errors = scene::derive(&spec(narrow(needed - 1)), Capacity::default()).unwrap_err();
        assert_eq!(errors[0].path, "scene.particles", "{kind} {search}");
        assert!(errors[0].allowed.contains(&format!("at least {needed} ")), "{kind} {search}: {}", errors[0].allowed);
        let out = run(narrow(needed));
        assert_eq!(out.summary.status, Status::Succeeded, "{kind} {search}: {:?}", out.summary.error);
        assert_eq!(out.summary.overlap.corrections, 0, "{kind} {search}");
        assert_eq!(out.summary.neighbour_shell, (search == "lists").then_some(0.5), "{kind} {search}");
    }
}

/// A load far beyond the paper's drives the plate so fast that contact times lose
/// their precision (such runs ended in overlaps at P* = 7e15 and 4e17): it is
/// refused with the largest force the cell takes.
#[test]
fn an_impossible_load_is_refused_with_the_largest_force_the_cell_takes() {
    let mut s: serde_json::Value =
        serde_json::from_str(include_str!("../examples/paper/fig12-load-400N.json")).unwrap();
    assert!(scene::derive(&spec(s.clone()), Capacity::default()).is_ok(), "fig. 12's 400 N is allowed");
    s["scene"]["load"]["force"] = json!(1e8);
    let errors = scene::derive(&spec(s), Capacity::default()).unwrap_err();
    assert_eq!(errors[0].path, "scene.load.force");
    assert!(errors[0].allowed.contains("P* = 1e7"), "{}", errors[0].allowed);
}

/// A run whose length validation cannot know (here a count of events) and whose
/// stress bins are very fine stops with `output_limit` once its series reach their
/// bound, instead of filling the memory; what it measured up to then is kept.
#[test]
fn a_series_past_its_bound_ends_the_run_with_output_limit() {
    let out = run(json!({
        "scene": {"kind": "couette", "particles": 300, "solid_fraction": 0.4, "gap": 0.024,
                  "wall_spheres_per_side": 8, "shear_rate": 10.0, "temperature": 1e-3},
        "run": {"until": {"events": 1_000_000_000u64}},
        "observe": {"stress_bin_t_star": 1e-9}
    }));
    assert_eq!(out.summary.status, Status::Failed);
    let error = out.summary.error.as_ref().unwrap();
    assert_eq!(error.code, "output_limit", "{}", error.message);
    assert!(error.message.contains("observe.stress_bin_t_star"), "{}", error.message);
    assert!(out.summary.events > 0 && out.summary.events < 1_000_000_000);
    assert!(out.summary.energy.residual.abs() < 1e-9);
}

/// A bed at rest under gravity, sheared slowly at its top, spends its collisions in
/// lasting contacts at the bottom and advances time so slowly that it could never
/// reach t* = 150 within its wall-time limit: it fails as `stalled` once a quarter
/// of the limit is spent (not at the limit), and the summary says where its
/// collisions gather.
#[test]
fn a_resting_bed_that_cannot_finish_in_its_budget_is_stalled_early_with_evidence() {
    let limit = 10.0;
    let out = run(json!({
        "scene": {"kind": "couette", "particles": 300, "solid_fraction": 0.3, "gap": 0.03,
                  "wall_spheres_per_side": 8, "shear_rate": 0.5, "drive": "top", "gravity": 9.81,
                  "temperature": 1e-4},
        "material": {"restitution": {"model": "constant", "e0": 0.8}},
        "run": {"max_wall_seconds": limit}
    }));
    let s = &out.summary;
    let error = s.error.as_ref().unwrap();
    assert_eq!(error.code, "stalled", "{}", error.message);
    assert_eq!(s.progress.windows.len(), 8);
    let last = s.progress.windows[7];
    assert!(last.shorter_than_contact > 0.5, "{last:?}");
    let cluster = s.progress.cluster.unwrap();
    assert!(cluster.fraction_of_particles < 0.5);
    assert!(cluster.z_range[1] < 0.5 * s.scene.lz, "{cluster:?}");
    assert!(s.energy.residual.abs() < 1e-9);
}

/// Setup answers cancel: a caller that asks to stop while the random start is
/// packed gets `Stopped` from the packing, not a run (a packing of 2·10⁶ spheres
/// takes minutes, and a cancel or a shutdown used to wait for it).
#[test]
fn a_cancel_during_packing_stops_the_packing() {
    use granflow::scene::{init::PackingError, SceneError};
    let spec = spec(box_spec(0.5, 20_000, 1.0, json!({"collisions_per_particle": 1.0})));
    let mut asked = 0;
    let result = granflow::job::run(&spec, Capacity::default(), None, &mut |u| {
        asked += 1;
        assert_eq!(u.progress.fraction, 0.0);
        Control::Cancel
    });
    assert!(matches!(result, Err(SceneError::Packing(PackingError::Stopped))), "{:?}", result.err());
    assert_eq!(asked, 1, "the packing stops at its first question");
}

/// Shell centres are single precision: a shell thinner than 100 roundings of the
/// box's largest coordinate is refused for lists, with the least shell named, and
/// `auto` takes the cells there.
#[test]
fn a_shell_too_thin_for_its_box_is_refused() {
    let mut s = box_spec(1e-6, 1000, 1.0, json!({"events": 1000}));
    s["run"]["search"] = json!("lists");
    s["run"]["shell"] = json!(0.01);
    let errors = scene::derive(&spec(s.clone()), Capacity::default()).unwrap_err();
    assert_eq!(errors[0].path, "run.shell");
    assert!(errors[0].allowed.contains("single precision"), "{}", errors[0].allowed);
    s["run"]["shell"] = json!(0.1);
    assert!(scene::derive(&spec(s), Capacity::default()).is_ok());
}
