//! Properties over generated specs, stiff and extreme ones included: every spec is
//! either rejected with named fields or runs to an end (succeeded, or failed with a
//! typed code) with finite numbers in its report; nothing panics, hangs or gives NaN.

use granflow::job::{self, Control, Status, Summary};
use granflow::scene;
use granflow::spec::{Capacity, JobSpec};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};
use serde_json::{json, Value};

/// What a run may end with besides success. `overlap` and `non_finite` are not
/// among them: on a valid spec either is a missed collision or lost precision.
const FAILURE_CODES: [&str; 6] =
    ["inelastic_collapse", "max_events", "max_wall_seconds", "plate_out_of_range", "stalled", "output_limit"];

/// A log-uniform value in [10^lo, 10^hi].
fn log_uniform(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (lo..=hi).prop_map(|e| 10f64.powf(e))
}

/// Restitution at and between the ends of its range, constant or velocity-dependent.
fn restitution() -> impl Strategy<Value = Value> {
    let e0 = prop_oneof![Just(0.0), Just(1.0), 0.0..=1.0];
    (e0, any::<bool>()).prop_map(|(e0, constant)| {
        let model = if constant { "constant" } else { "velocity_dependent" };
        json!({"model": model, "e0": e0})
    })
}

fn material() -> impl Strategy<Value = Value> {
    let friction = prop_oneof![Just(0.0), 0.0..=2.0];
    let tc = prop_oneof![Just(None), log_uniform(-9.0, -3.0).prop_map(Some)];
    (restitution(), friction, 0.0..=1.0, tc)
        .prop_map(|(r, mu, beta0, tc)| json!({"restitution": r, "friction": mu, "beta0": beta0, "tc": tc}))
}

/// Box, Lees–Edwards or Couette (with or without gravity and load control), from
/// dilute to the densest random start, at scales from micrometres to a metre.
fn scene() -> impl Strategy<Value = Value> {
    let common = (10u64..1500, 0.01..0.62, log_uniform(-6.0, 0.0), log_uniform(0.0, 4.0), log_uniform(-12.0, 2.0));
    let kind = prop_oneof![Just("box"), Just("lees_edwards"), Just("couette")];
    let walls = (2u64..12, log_uniform(0.5, 1.5), prop_oneof![Just(0.0), log_uniform(-1.0, 2.0)]);
    let load = prop_oneof![Just(None), log_uniform(-6.0, 2.0).prop_map(Some)];
    (kind, common, log_uniform(-3.0, 3.0), walls, load).prop_map(
        |(kind, (n, phi, sigma, rho, temperature), shear_rate, (per_side, gap_in_sigma, g), load)| {
            let mut s = json!({"kind": kind, "particles": n, "solid_fraction": phi, "diameter": sigma,
                               "density": rho, "temperature": temperature});
            if kind != "box" {
                s["shear_rate"] = json!(shear_rate);
            }
            if kind == "couette" {
                s["wall_spheres_per_side"] = json!(per_side);
                s["gap"] = json!(gap_in_sigma * 10.0 * sigma);
                s["gravity"] = json!(g);
                if let Some(force) = load {
                    s["drive"] = json!("top");
                    s["load"] = json!({"force": force});
                }
            }
            s
        },
    )
}

fn spec() -> impl Strategy<Value = Value> {
    (scene(), material(), any::<u64>()).prop_map(|(scene, material, seed)| {
        json!({"scene": scene, "material": material,
               "run": {"until": {"events": 200_000}, "seed": seed, "max_wall_seconds": 1.0}})
    })
}

/// The numbers of a report that must always be finite.
fn assert_finite(s: &Summary) {
    let e = &s.energy;
    let numbers = [
        s.wall_seconds,
        s.events_per_second,
        s.t,
        e.translational,
        e.rotational,
        e.potential,
        e.dissipated,
        e.plate_work,
        e.hop_energy,
        s.overlap.max_relative,
    ];
    assert!(numbers.iter().all(|x| x.is_finite()), "non-finite report: {numbers:?}");
    let optional = [s.t_star, s.momentum_drift, s.pressure_reduced, s.mean_free_time, s.temperature];
    assert!(optional.iter().flatten().all(|x| x.is_finite()), "non-finite report: {optional:?}");
    if let Some(p) = s.stress_tensor {
        assert!(p.iter().flatten().all(|x| x.is_finite()), "non-finite stress tensor {p:?}");
    }
}

fn config(cases: u32) -> Config {
    Config { cases, rng_seed: RngSeed::Fixed(11), failure_persistence: None, ..Config::default() }
}

/// How the generated specs ended, counted so that the property cannot hold by
/// rejecting everything.
#[derive(Debug, Default)]
struct Tally {
    rejected: usize,
    unbuildable: usize,
    succeeded: usize,
    failed: std::collections::BTreeMap<String, usize>,
}

/// Generated specs per run of the suite (each runs for at most 1 s).
const CASES: u32 = 200;

#[test]
fn every_valid_spec_runs_to_a_typed_end() {
    let tally = std::cell::RefCell::new(Tally::default());
    let mut runner = TestRunner::new(config(CASES));
    let result = runner.run(&spec(), |json| {
        let spec: JobSpec = serde_json::from_value(json.clone()).expect("generated specs parse");
        let mut tally = tally.borrow_mut();
        // as `granflow validate` and the service check it
        if let Err(errors) = scene::derive(&spec, Capacity::default()) {
            // rejected: every problem named by its field
            prop_assert!(errors.iter().all(|e| e.path.starts_with("scene.") || e.path.starts_with("material.")));
            tally.rejected += 1;
            return Ok(());
        }
        let outcome = match job::run(&spec, Capacity::default(), None, &mut |_| Control::Continue) {
            Ok(outcome) => outcome,
            // a packing that cannot be made is a typed error with a message
            Err(e) => {
                prop_assert!(!e.to_string().is_empty());
                tally.unbuildable += 1;
                return Ok(());
            }
        };
        let s = &outcome.summary;
        match s.status {
            Status::Succeeded => {
                prop_assert!(s.error.is_none());
                tally.succeeded += 1;
            }
            Status::Failed => {
                let code = &s.error.as_ref().expect("a failure has a report").code;
                prop_assert!(FAILURE_CODES.contains(&code.as_str()), "failure {code}: {:?} for {json}", s.error);
                *tally.failed.entry(code.clone()).or_default() += 1;
            }
            other => prop_assert!(false, "a finished run has status {other:?}"),
        }
        assert_finite(s);
        // the run stops at its end or before (no wall-clock bound: CI may be loaded)
        prop_assert!(s.events <= 200_000, "{} events for {json}", s.events);
        Ok(())
    });
    let tally = tally.into_inner();
    eprintln!("{tally:?}");
    result.expect("property");
    let ran = tally.succeeded + tally.failed.values().sum::<usize>();
    assert!(ran >= CASES as usize / 2, "only {ran} of {CASES} generated specs ran: {tally:?}");
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn bad_values_in_numeric_fields_are_refused_without_panic(
        json in spec(),
        field in prop::sample::select(vec![
            "/scene/particles", "/scene/solid_fraction", "/scene/diameter", "/scene/density", "/scene/temperature",
            "/scene/shear_rate", "/material/friction", "/material/beta0", "/material/restitution/e0", "/run/seed",
        ]),
        value in prop_oneof![Just(json!(-1)), Just(json!(0)), Just(json!(1e308)), Just(json!(-1e-308)),
                             Just(json!(u64::MAX)), Just(json!("1")), Just(json!(null))],
    ) {
        let mut json = json;
        if let Some(slot) = json.pointer_mut(field) {
            *slot = value;
        }
        // refused by the parser, or checked as `granflow validate` checks it
        if let Ok(spec) = serde_json::from_value::<JobSpec>(json) {
            if let Err(errors) = scene::derive(&spec, Capacity::default()) {
                prop_assert!(errors.iter().all(|e| !e.path.is_empty() && !e.allowed.is_empty()));
            }
        }
    }
}
