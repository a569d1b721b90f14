//! The paper study's probes: where our numbers differ from the paper's, the runs
//! that test a cause (the measurement, V0, β0, the start, the density, the TC model,
//! the load, the run length), each reported as a table.

use super::analysis::{
    block_mean, fixed, peak_over_mean, pm, q6_plateau, rigid_band, run_half_t_star, slab_q6, window_signal, BLOCKS,
};
use super::readback::Run;
use super::report::{ProbeTable, Report};
use crate::observe::distribution;
use crate::observe::wall_stress::{plate_stress, StressRow};

pub(super) fn all(r: &mut Report) {
    measurement(r);
    restitution(r);
    starts(r);
    density(r);
    tc_model(r);
    loads(r);
    run_length(r);
}

fn table(r: &mut Report, title: &str, question: &str, header: &[&'static str], rows: Vec<Vec<String>>) {
    if !rows.is_empty() {
        r.tables.push(ProbeTable { title: title.into(), question: question.into(), header: header.to_vec(), rows });
    }
}

fn number(run: &Run, path: &[&str], digits: usize) -> String {
    fixed(run.number(path).unwrap_or(f64::NAN), digits)
}

/// A number to four decimals without trailing zeros (400, 0.1, 0.0163).
fn significant(x: f64) -> String {
    let text = fixed(x, 4);
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

/// A number in exponent form, or a dash when there is none.
fn sci(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.2e}")
    } else {
        "–".into()
    }
}

/// Energy dissipated per collision (pairs and walls) over the run, in m U².
fn dissipated_per_collision(run: &Run) -> f64 {
    let collisions = run.number(&["collisions"]).unwrap_or(f64::NAN) + run.number(&["wall_collisions"]).unwrap_or(0.0);
    let mass = run.number(&["scene", "particle_mass"]).unwrap_or(f64::NAN);
    let u = run.number(&["scene", "plate_speed"]).unwrap_or(f64::NAN);
    run.number(&["energy", "dissipated"]).unwrap_or(f64::NAN) / collisions / (mass * u * u)
}

/// Mean, largest over mean and the fits of a signal, as table cells.
fn shape(signal: &[f64]) -> Vec<String> {
    let s = plate_stress(signal);
    let ks = |x: Option<f64>| fixed(x.unwrap_or(f64::NAN), 3);
    vec![
        fixed(s.mean, 2),
        fixed(s.max_over_mean, 2),
        s.best_fit.map_or("–".into(), |f| format!("{f:?}").to_lowercase()),
        ks(s.gaussian.map(|g| g.ks)),
        ks(s.exponential.map(|e| e.ks)),
    ]
}

/// P* of the top plate over the second half, binned `k` times wider (the mean of
/// `k` consecutive bins is the stress over their span).
fn rebinned(rows: &[StressRow], from_t: f64, k: usize) -> Vec<f64> {
    let window: Vec<f64> = rows.iter().filter(|r| r.t >= from_t).map(|r| r.p_star_top).collect();
    window.chunks_exact(k).map(|c| c.iter().sum::<f64>() / k as f64).collect()
}

fn measurement(r: &mut Report) {
    let mut rows = Vec::new();
    let mut bins = (f64::NAN, f64::NAN);
    for (name, material) in [
        ("probe-measurement", "smooth e0 0.93"),
        ("probe-measurement-steel", "steel"),
        ("probe-measurement-glass", "glass"),
    ] {
        let Some(run) = r.run(name) else { continue };
        let bin = run.spec.observe.stress_bin_t_star;
        let t_star = run.number(&["t_star"]).unwrap_or(f64::NAN);
        // impacts on one plate per unit t*, and the transducer's share of them
        let per_t_star = run.number(&["wall_collisions"]).unwrap_or(0.0) / 2.0 / t_star;
        let plate_spheres = run.number(&["scene", "wall_spheres"]).unwrap_or(1.0);
        let covered = run.summary["transducer"]["hemispheres"][1].as_f64().unwrap_or(0.0);
        bins = (t_star, covered);
        let from = run.window_start();
        let areas = [("whole plate", &run.stress, 1.0), ("transducer", &run.transducer, covered / plate_spheres)];
        for (area, series, share) in areas {
            for k in [1, 10, 100] {
                let signal = rebinned(series, from, k);
                if signal.len() < 10 {
                    continue;
                }
                let impacts = per_t_star * share * bin * k as f64;
                let mut row = vec![material.to_string(), area.to_string(), fixed(bin * k as f64, 4), fixed(impacts, 1)];
                row.extend(shape(&signal));
                rows.push(row);
            }
        }
    }
    let (t_star, covered) = bins;
    table(
        r,
        "How the stress is measured",
        &format!("γ = 4 s⁻¹ from the ordered start (t* = {t_star:.0}, the second half): the top plate's P* over the whole plate and over a transducer of 1 cm at its centre ({covered:.0} hemispheres), in bins of three widths, for smooth spheres and both rough materials. The paper does not say over what area or time it sampled its stress."),
        &["material", "area", "bin Δt*", "impacts per bin", "mean P*", "max/mean", "best fit", "KS Gaussian", "KS exponential"],
        rows,
    );
}

fn restitution(r: &mut Report) {
    let mut rows = Vec::new();
    for (name, what) in [
        ("probe-v0-0.1U", "V0 = 0.1 U"),
        ("fig6-gamma4-e0.93", "V0 = U (default)"),
        ("probe-v0-10U", "V0 = 10 U"),
        ("probe-v0-scaled-gamma1.72", "V0 = U at γ = 1.72 s⁻¹ (the same dimensionless flow as at γ = 4)"),
        ("fig4-glass", "glass, β0 = 0 (the paper)"),
        ("probe-glass-beta0.5", "glass, β0 = 0.5"),
    ] {
        let Some(run) = r.run(name) else { continue };
        let (_, top) = window_signal(run, true);
        let per_collision = dissipated_per_collision(run);
        let mut row = vec![what.to_string(), name.to_string(), q6_plateau(run).map_or("–".into(), pm)];
        row.extend(shape(&top));
        row.push(sci(per_collision));
        row.push(number(run, &["sticking_fraction"], 3));
        rows.push(row);
    }
    table(
        r,
        "V0 and β0",
        "The paper gives no V0 for eq. 2 (ours defaults to the plate speed U) and uses β0 = 0. Smooth e0 0.93 at three V0, and rough glass at two β0, γ = 4 s⁻¹ from the ordered start; and V0 = U at another shear rate, where hard spheres with e(Vn/V0) have no scale of their own, so that t*, V* and P* must repeat γ = 4 s⁻¹ (the figs. 6–7 runs therefore hold V0 at 0.082 m/s, U at 4 s⁻¹): Q6 plateau, top P* over the second half, energy dissipated per collision in units of m U², and the fraction of collisions that roll without slipping.",
        &["case", "run", "Q6 plateau", "mean P*", "max/mean", "best fit", "KS Gaussian", "KS exponential", "dissipated per collision / (m U²)", "sticking"],
        rows,
    );
}

/// Q6 at t* = 0, its plateau and the top plate's PDF of one run, as cells.
fn order_and_stress(run: &Run) -> Vec<String> {
    let (_, top) = window_signal(run, true);
    let start = run.q6.first().and_then(|q| q.q6).unwrap_or(f64::NAN);
    let mean = run.profile_mean(run_half_t_star(run));
    let mut row = vec![fixed(start, 3), q6_plateau(run).map_or("–".into(), pm)];
    row.extend(shape(&top));
    row.push(peak_over_mean(&top).map_or("–".into(), pm));
    row.push(format!("{} of {}", rigid_band(&mean), mean.len()));
    row
}

fn starts(r: &mut Report) {
    let mut rows = Vec::new();
    for (name, what) in [
        ("order-phi0.54", "random (the ordering run itself)"),
        ("route-phi0.54", "the ordering run's final state (the paper's route)"),
        ("layered-phi0.54", "constructed: fcc slab in 0.01 ≤ Z* ≤ 0.2, random fluid"),
    ] {
        let Some(run) = r.run(name) else { continue };
        let mut row = vec![what.to_string(), name.to_string()];
        row.extend(order_and_stress(run));
        rows.push(row);
    }
    table(
        r,
        "The start: the paper's route against a constructed crystal, at φ = 0.54",
        "At φ = 0.568 no random fluid fits beside an fcc slab in 0.01 ≤ Z* ≤ 0.2 (the fluid would fill 0.666 of the room below it; `granflow validate` says so), so both starts are compared at φ = 0.54, the highest round value the constructed start builds at. Smooth e0 0.93, γ = 4 s⁻¹, t* = 150 each.",
        &["start", "run", "Q6 at t* = 0", "Q6 plateau", "mean P*", "max/mean", "best fit", "KS Gaussian", "KS exponential", "peaks over mean", "rigid band (layers)"],
        rows,
    );
}

fn density(r: &mut Report) {
    let mut rows = Vec::new();
    for (name, what) in [
        ("contrast-phi0.5-smooth", "φ 0.5, smooth e0 0.93, fcc slab start"),
        ("contrast-phi0.5-glass", "φ 0.5, glass e0 0.84 μ 0.41, fcc slab start"),
        ("fig6-gamma4-e0.93", "φ 0.568, smooth e0 0.93, ordered start"),
        ("fig4-glass", "φ 0.568, glass e0 0.84 μ 0.41, ordered start"),
    ] {
        let Some(run) = r.run(name) else { continue };
        let per_collision = dissipated_per_collision(run);
        let mean = run.profile_mean(run_half_t_star(run));
        let z = run.spec.observe.q6.z_star;
        let temperatures = |inside: bool| -> Vec<f64> {
            mean.iter()
                .filter(|l| (l.z_star >= z[0] && l.z_star <= z[1]) == inside)
                .filter_map(|l| l.temperature_star)
                .collect()
        };
        let average = |xs: Vec<f64>| if xs.is_empty() { f64::NAN } else { xs.iter().sum::<f64>() / xs.len() as f64 };
        // the gap's temperature, each layer weighted by the solid it holds
        let (weight, weighted) = mean
            .iter()
            .filter_map(|l| Some((l.solid_fraction, l.solid_fraction * l.temperature_star?)))
            .fold((0.0, 0.0), |(w, t), (a, b)| (w + a, t + b));
        let temperature = weighted / weight;
        let (_, top) = window_signal(run, true);
        let start = run.q6.first().and_then(|q| q.q6).unwrap_or(f64::NAN);
        rows.push(vec![
            what.to_string(),
            format!("{} → {}", fixed(start, 3), q6_plateau(run).map_or("–".into(), pm)),
            fixed(plate_stress(&top).mean, 2),
            plate_stress(&top).best_fit.map_or("–".into(), |f| format!("{f:?}").to_lowercase()),
            sci(per_collision),
            fixed(per_collision / temperature, 2),
            number(run, &["sticking_fraction"], 3),
            sci(average(temperatures(true))),
            sci(average(temperatures(false))),
        ]);
    }
    table(
        r,
        "The smooth/rough contrast against the density",
        "Smooth spheres and rough glass at φ = 0.5 from an fcc slab (where the issue that asked for this study saw the smooth ones melt and the rough keep their order, the reverse of the paper's figs. 4–5) and at φ = 0.568 from the ordered start. Energy dissipated per collision (in m U², and in m T with T the gap's mean granular temperature: the share of the thermal energy a collision takes), the share of collisions that roll without slipping, and the granular temperature T* (velocity variance per component over U²) inside and outside the slab of the Q6 measurement, over the second half.",
        &["case", "Q6 t* = 0 → plateau", "mean top P*", "best fit", "dissipated per collision / (m U²)", "the same / (m T)", "sticking", "T* in the Q6 slab", "T* elsewhere"],
        rows,
    );
}

/// Status, reach, cost and the contact evidence of a run, as cells.
fn reach(run: &Run) -> Vec<String> {
    let status = match run.text(&["error", "code"]) {
        Some(code) => format!("failed: {code}"),
        None => run.text(&["status"]).unwrap_or("–").to_string(),
    };
    let t_star = run.number(&["t_star"]).unwrap_or(f64::NAN);
    let wall = run.number(&["wall_seconds"]).unwrap_or(f64::NAN);
    vec![
        status,
        fixed(t_star, 3),
        fixed(wall, 0),
        sci(t_star / wall),
        format!("{:.1} %", 100.0 * run.number(&["free_times", "shorter_than_contact"]).unwrap_or(f64::NAN)),
        sci(run.number(&["free_times", "mean"]).unwrap_or(f64::NAN)),
    ]
}

fn tc_model(r: &mut Report) {
    let mut rows = Vec::new();
    for (name, what) in [
        ("probe-gravity-no-tc", "none"),
        ("probe-gravity-tc2us", "2 µs"),
        ("fig10-gravity-smooth", "20 µs (fig. 10)"),
        ("probe-gravity-load", "20 µs, top plate (10 g) under 0.1 N instead of fixed"),
    ] {
        let Some(run) = r.run(name) else { continue };
        let mut row = vec![what.to_string(), name.to_string()];
        row.extend(reach(run));
        row.push(number(run, &["overlap", "hop_kicks"], 0));
        let sigma = run.spec.scene.diameter;
        let (q6, bonds) = slab_q6(&run.final_state, sigma, [0.1, 0.2]);
        row.push(format!("{} ({bonds} bonds)", fixed(q6.unwrap_or(f64::NAN), 3)));
        rows.push(row);
    }
    table(
        r,
        "The TC model under gravity",
        "Fig. 10's case (gravity, top plate at γ = 13 s⁻¹, smooth e0 0.93, from the ordered start) with three TC durations t_c (Luding & McNamara: a collision within t_c of a particle's previous one is elastic); the probes run to t* = 5 or 300 s. The Hertz contact duration of glass at these speeds is 20–30 µs.",
        &["t_c", "run", "status", "t* reached", "wall s", "t* per wall s", "free times < Hertz contact", "mean free time (s)", "hop kicks", "Q6 in 0.1 < Z* < 0.2 at the end"],
        rows,
    );
}

fn loads(r: &mut Report) {
    let mut rows = Vec::new();
    for name in [
        "probe-load-0.1N",
        "probe-load-1N",
        "probe-load-10N",
        "probe-load-100N",
        "fig12-load-400N",
        "probe-load-400N-fine",
    ] {
        let Some(run) = r.run(name) else { continue };
        let load = run.spec.scene.load.as_ref();
        let force = load.map_or(f64::NAN, |l| l.force);
        let updates = load.map_or(f64::NAN, |l| l.update_t_star);
        let lz = run.number(&["scene", "lz"]).unwrap_or(f64::NAN);
        let mut row =
            vec![format!("{} N", significant(force)), fixed(updates, 4), number(run, &["load", "imposed_p_star"], 1)];
        row.extend(reach(run));
        row.push(fixed(run.number(&["load", "mean_gap"]).unwrap_or(f64::NAN) / lz, 4));
        rows.push(row);
    }
    table(
        r,
        "How much load the hard-sphere model carries",
        "Fig. 12's case (top plate on a spring under a constant load W, bottom fixed, smooth e0 0.84, γ = 4 s⁻¹, t_c = 20 µs, from the ordered start) at five loads; the fixed-volume runs have P* ≈ 13–30. Where most free times are shorter than the Hertz contact duration the particles are in lasting contact and hard spheres do not describe them.",
        &["W", "plate update Δt*", "imposed P*", "status", "t* reached", "wall s", "t* per wall s", "free times < Hertz contact", "mean free time (s)", "mean gap / Lz"],
        rows,
    );
}

fn run_length(r: &mut Report) {
    let Some(run) = r.run("fig6-gamma4-e0.93") else { return };
    let from = run_half_t_star(run);
    let mut rows = Vec::new();
    for length in [5.0, 10.0, 20.0, 40.0, 75.0] {
        let stress: Vec<f64> =
            run.stress.iter().filter(|s| s.t_star >= from && s.t_star < from + length).map(|s| s.p_star_top).collect();
        let q6: Vec<f64> =
            run.q6.iter().filter(|q| q.t_star >= from && q.t_star < from + length).filter_map(|q| q.q6).collect();
        if stress.len() < 2 * BLOCKS {
            continue;
        }
        let fits = distribution::fit(&stress);
        rows.push(vec![
            fixed(length, 0),
            block_mean(&stress, BLOCKS).map_or("–".into(), pm),
            block_mean(&q6, BLOCKS).map_or("–".into(), pm),
            fits.as_ref().map_or("–".into(), |f| fixed(f.gaussian.ks, 3)),
            fits.as_ref().map_or("–".into(), |f| fixed(f.exponential.log_likelihood - f.gaussian.log_likelihood, 3)),
            fixed(
                length * run.number(&["wall_seconds"]).unwrap_or(f64::NAN)
                    / run.number(&["t_star"]).unwrap_or(f64::NAN),
                0,
            ),
        ]);
    }
    table(
        r,
        "Error against run length",
        "Smooth e0 0.93, γ = 4 s⁻¹: the observables over windows of growing length from the start of the averaging half (t* = 75), with block-mean error bars, and the wall time such a window costs on this machine. Δ ln L < 0 means the Gaussian fits better.",
        &["window (t*)", "mean top P*", "Q6", "KS Gaussian", "Δ ln L (exp − Gauss)", "wall s"],
        rows,
    );
}
