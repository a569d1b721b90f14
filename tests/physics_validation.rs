//! The engine against the hard-sphere and granular-gas literature
//! (../shared/REFERENCES.md). Every tolerance is the statistical error of the runs
//! (standard error over independent seeds) times the two-sided 10⁻³ Student-t
//! quantile for their number (`common::t_999`), plus the stated accuracy of the
//! reference where it is not exact.

mod common;

use common::{mean_se, run, slope, t_999, UNIT_DENSITY};
use granflow::job::Status;
use granflow::physics::kinetic::enskog_rate;
use serde_json::json;

fn elastic_box(phi: f64, n: u64, seed: u64, collisions_per_particle: f64) -> serde_json::Value {
    json!({
        "scene": {"kind": "box", "particles": n, "diameter": 1.0, "density": UNIT_DENSITY,
                  "solid_fraction": phi, "temperature": 1.0},
        "material": {"restitution": {"model": "constant", "e0": 1.0}},
        "run": {"until": {"collisions_per_particle": collisions_per_particle}, "seed": seed}
    })
}

/// Z = P/(nT) from the collision virial against Carnahan–Starling, which is within
/// 0.3 % of simulation in the stable fluid (Hansen-Goos 2016).
#[test]
fn elastic_box_pressure_follows_carnahan_starling() {
    for (phi, z_cs) in [(0.1, 1.5213), (0.3, 3.9738), (0.45, 9.3847)] {
        let z: Vec<f64> = (1..=4)
            .map(|seed| {
                let out = run(elastic_box(phi, 2000, seed, 200.0));
                assert_eq!(out.summary.status, Status::Succeeded);
                out.summary.pressure_reduced.expect("box reports Z")
            })
            .collect();
        let (mean, se) = mean_se(&z);
        let err = (mean - z_cs).abs();
        eprintln!("phi {phi}: Z = {mean:.4} ± {se:.4} (CS {z_cs}), {:.3} %", 100.0 * err / z_cs);
        assert!(err < 0.01 * z_cs, "phi {phi}: Z = {mean} vs CS {z_cs}: more than 1 %");
        assert!(err < t_999(z.len()) * se + 0.003 * z_cs, "phi {phi}: Z = {mean} ± {se} vs CS {z_cs}");
    }
}

/// 10⁷ events of an elastic box: energy to 1e-10 relative, momentum stays zero.
#[test]
fn elastic_box_conserves_energy_and_momentum_over_ten_million_events() {
    let mut spec = elastic_box(0.45, 4000, 7, 0.0);
    spec["run"]["until"] = json!({"events": 10_000_000u64});
    let out = run(spec);
    let s = &out.summary;
    assert_eq!(s.status, Status::Succeeded);
    assert!(s.events >= 10_000_000);
    eprintln!(
        "energy residual {:e}, momentum drift {:e}, max overlap {:e}",
        s.energy.residual,
        s.momentum_drift.unwrap(),
        s.overlap.max_relative
    );
    assert!(s.energy.residual.abs() < 1e-10, "energy drift {}", s.energy.residual);
    let drift = s.momentum_drift.expect("a box conserves momentum");
    assert!(drift < 1e-12, "momentum drift {drift}");
    assert!(s.overlap.max_relative < 1e-10);
    assert_eq!(s.energy.dissipated, 0.0);
}

fn cooling_box(seed: u64, e: f64, friction: f64, beta0: f64, cpp: f64) -> serde_json::Value {
    // φ = 0.1 with N = 500: L = 13.8σ, below half the clustering length L_c ≈ 28σ at e = 0.9
    json!({
        "scene": {"kind": "box", "particles": 500, "diameter": 1.0, "density": UNIT_DENSITY,
                  "solid_fraction": 0.1, "temperature": 1.0},
        "material": {"restitution": {"model": "constant", "e0": e}, "friction": friction, "beta0": beta0},
        "run": {"until": {"collisions_per_particle": cpp}, "seed": seed},
        "observe": {"sample_every": {"collisions_per_particle": 0.25}}
    })
}

/// Haff's law for smooth spheres at e = 0.9: T = T0 exp(−(1 − e²)(1 + 3a2/16) c/3)
/// after c collisions per particle (exact in the homogeneous state, Sonine a2 of van
/// Noije & Ernst), and T = T0/(1 + t/τ)² with τ from the Enskog rate at T0, which
/// is a few per cent off at φ = 0.1 (allowed: 3 %).
#[test]
fn inelastic_box_cools_by_haffs_law() {
    let e: f64 = 0.9;
    let a2 = 16.0 * (1.0 - e) * (1.0 - 2.0 * e * e) / (81.0 - 17.0 * e + 30.0 * e * e * (1.0 - e));
    let rate_per_collision = (1.0 - e * e) * (1.0 + 3.0 * a2 / 16.0) / 3.0;
    let (mut per_collision, mut per_time) = (Vec::new(), Vec::new());
    let mut enskog_inverse_tau = 0.0;
    for seed in 1..=8 {
        let out = run(cooling_box(seed, e, 0.0, 0.0, 40.0));
        assert_eq!(out.summary.status, Status::Succeeded);
        let d = &out.summary.scene;
        let n = d.particles as f64;
        let t0 = out.series[0].t_translational;
        enskog_inverse_tau = (1.0 - e * e)
            * (1.0 + 3.0 * a2 / 16.0)
            * enskog_rate(d.number_density, 1.0, d.solid_fraction, d.temperature, d.particle_mass)
            / 6.0;
        // skip the first 2 collisions per particle: the Maxwellian start relaxes to the HCS
        let rows: Vec<_> = out.series.iter().filter(|r| 2.0 * r.collisions as f64 / n >= 2.0).collect();
        let c: Vec<f64> = rows.iter().map(|r| 2.0 * r.collisions as f64 / n).collect();
        let ln_t: Vec<f64> = rows.iter().map(|r| (r.t_translational / t0).ln()).collect();
        per_collision.push(-slope(&c, &ln_t));
        let t: Vec<f64> = rows.iter().map(|r| r.t).collect();
        let inv_sqrt: Vec<f64> = rows.iter().map(|r| (t0 / r.t_translational).sqrt()).collect();
        per_time.push(slope(&t, &inv_sqrt));
    }
    let (k, k_se) = mean_se(&per_collision);
    eprintln!("cooling per collision {k:.5} ± {k_se:.5} (theory {rate_per_collision:.5})");
    assert!((k - rate_per_collision).abs() < t_999(per_collision.len()) * k_se + 0.002 * rate_per_collision);
    let (inv_tau, inv_tau_se) = mean_se(&per_time);
    eprintln!("1/tau {inv_tau:.5} ± {inv_tau_se:.5} (Enskog {enskog_inverse_tau:.5})");
    assert!((inv_tau - enskog_inverse_tau).abs() < t_999(per_time.len()) * inv_tau_se + 0.03 * enskog_inverse_tau);
}

/// Rough spheres with constant β (μ so large that Coulomb never limits β): the
/// homogeneous cooling state has a fixed T_rot/T_tr. With A = (1 − e²)/4 + η(1 − η),
/// B = η²/K, C = (η/K)(1 − η/K), η = K(1 + β)/(2(1 + K)), the mean-field balance
/// (Huthmann & Zippelius 1997; Luding et al. 1998, rederived for 3 rotational
/// degrees of freedom) gives r = [A − C + sqrt((A − C)² + 4B²)]/(2B). Molecular
/// chaos at φ = 0.1 is good to a few per cent (allowed: 3 %).
#[test]
fn rough_cooling_box_reaches_the_mean_field_spin_ratio() {
    let (e, k): (f64, f64) = (0.9, 0.4);
    for beta in [0.0, 0.5] {
        let eta = k * (1.0 + beta) / (2.0 * (1.0 + k));
        let a = (1.0 - e * e) / 4.0 + eta * (1.0 - eta);
        let b = eta * eta / k;
        let c = eta / k * (1.0 - eta / k);
        let theory = (a - c + ((a - c).powi(2) + 4.0 * b * b).sqrt()) / (2.0 * b);
        let ratios: Vec<f64> = (1..=6)
            .map(|seed| {
                let out = run(cooling_box(seed, e, 1e6, beta, 30.0));
                assert_eq!(out.summary.status, Status::Succeeded);
                // Coulomb never limits β: every collision rolls without slipping
                assert!(out.summary.sticking_fraction.unwrap() > 0.999, "{:?}", out.summary.sticking_fraction);
                let n = out.summary.scene.particles as f64;
                let late: Vec<f64> = out
                    .series
                    .iter()
                    .filter(|r| 2.0 * r.collisions as f64 / n >= 10.0)
                    .map(|r| r.t_rotational / r.t_translational)
                    .collect();
                late.iter().sum::<f64>() / late.len() as f64
            })
            .collect();
        let (mean, se) = mean_se(&ratios);
        eprintln!("beta0 {beta}: T_rot/T_tr = {mean:.4} ± {se:.4} (mean field {theory:.4})");
        assert!((mean - theory).abs() < t_999(ratios.len()) * se + 0.03 * theory, "beta0 {beta}: {mean} vs {theory}");
    }
}

/// Weak friction (μ = 0.01, e = 0.9): a collision rolls without slipping only when
/// |Vt| < μ(1 + e)(1 + 1/K)|Vn|/(1 + β0) = 0.0665 |Vn| (paper eq. 6), an impact
/// within 3.8° of head-on; with the rate weighting sin θ cos θ of isotropic impacts
/// that is sin²(3.8°) = 0.44 % of them (spins widen Vt a little). Smooth spheres
/// report no such fraction.
#[test]
fn weak_friction_rarely_sticks() {
    let out = run(cooling_box(1, 0.9, 0.01, 0.0, 20.0));
    let fraction = out.summary.sticking_fraction.unwrap();
    eprintln!("sticking fraction at mu = 0.01: {fraction:.5}");
    assert!(fraction > 0.0 && fraction < 0.01, "{fraction}");
    assert_eq!(run(cooling_box(1, 0.9, 0.0, 0.0, 5.0)).summary.sticking_fraction, None);
}

/// Uniform shear with e = 0.9: after the transient the temperature stops drifting,
/// and shear heating −P_xz γ V balances the collisional dissipation rate.
#[test]
fn sheared_inelastic_flow_reaches_a_balanced_steady_state() {
    let gamma = 1.0;
    let mut t_late_drift = Vec::new();
    let mut balance = Vec::new();
    for seed in 1..=4 {
        let out = run(json!({
            "scene": {"kind": "lees_edwards", "particles": 1000, "diameter": 1.0, "density": UNIT_DENSITY,
                      "solid_fraction": 0.3, "temperature": 1.0, "shear_rate": gamma},
            "material": {"restitution": {"model": "constant", "e0": 0.9}},
            "run": {"until": {"t_star": 30.0}, "seed": seed}
        }));
        let s = &out.summary;
        assert_eq!(s.status, Status::Succeeded);
        assert!(s.energy.residual.abs() < 1e-10, "energy bookkeeping {}", s.energy.residual);
        let (t_half, t_end) = (s.averaging.from_t, s.averaging.to_t);
        let t_mid = 0.5 * (t_half + t_end);
        let mean_t = |lo: f64, hi: f64| {
            let xs: Vec<f64> =
                out.series.iter().filter(|r| r.t >= lo && r.t <= hi).map(|r| r.t_translational).collect();
            xs.iter().sum::<f64>() / xs.len() as f64
        };
        t_late_drift.push((mean_t(t_mid, t_end) - mean_t(t_half, t_mid)) / s.temperature.unwrap());
        let at = |t: f64| out.series.iter().find(|r| r.t >= t).unwrap();
        let (a, b) = (at(t_half), out.series.last().unwrap());
        let dissipation_rate = (b.dissipated - a.dissipated) / (b.t - a.t);
        let d = &s.scene;
        let heating = -s.stress_tensor.unwrap()[0][2] * gamma * d.lx * d.ly * d.lz;
        balance.push(heating / dissipation_rate - 1.0);
    }
    let (drift, drift_se) = mean_se(&t_late_drift);
    let (imbalance, imbalance_se) = mean_se(&balance);
    eprintln!("late temperature drift {drift:.4} ± {drift_se:.4}; heating/dissipation − 1 = {imbalance:.4} ± {imbalance_se:.4}");
    assert!(
        drift.abs() < t_999(t_late_drift.len()) * drift_se + 1e-3,
        "temperature still drifts: {drift} ± {drift_se}"
    );
    assert!(
        imbalance.abs() < t_999(balance.len()) * imbalance_se + 2e-3,
        "heating and dissipation differ: {imbalance} ± {imbalance_se}"
    );
}
