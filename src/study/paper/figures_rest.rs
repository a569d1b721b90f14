//! The paper's other figures: shear rates (figs. 6–7), periodicity (8–9), gravity
//! (10–11), the load (12) and free times (1).

use super::cases::SHEAR_RATES;
use super::central::{material_runs, window};
use super::claims::{Claim, Measure, Ours};
use super::panels::{profile_panel, projection_panel, scalogram, stress_panels};
use super::report::Report;
use super::statements;
use crate::job::Status;
use crate::observe::wall_stress::plate_stress;
use crate::study::analysis::{
    by_layers, dominant_frequency, fixed, melts, peak_over_mean, q6_plateau, q6_series, ridge_persistence,
    run_half_t_star, settling_t_star, slab_q6, solid_plateau, window_signal, Spectrum,
};
use crate::study::figures::{Mark, Panel, Series, PALETTE};
use crate::study::readback::Run;
use crate::study::StudyError;

fn family(run: &Run, top: bool) -> Option<String> {
    let (_, signal) = window_signal(run, top);
    plate_stress(&signal).best_fit.map(|f| f.name().to_string())
}

fn one(run: Option<&Run>, f: impl Fn(&Run) -> Option<String>) -> Ours {
    match run.and_then(f) {
        Some(o) => Ours::Outcomes(vec![o]),
        None => Ours::Missing("the run did not finish".into()),
    }
}

fn number(run: Option<&Run>, f: impl Fn(&Run) -> Option<(f64, f64)>) -> Ours {
    match run.and_then(f) {
        Some(m) if m.0.is_finite() => Ours::Number(Measure::one(m)),
        _ => Ours::Missing("the run did not finish".into()),
    }
}

/// Figs. 6–7: smooth spheres at four shear rates (4 s⁻¹ is the central test's first
/// replica), V0 fixed at 0.082 m/s.
pub(super) fn shear_rates(r: &mut Report) -> Result<(), StudyError> {
    let mut rows = Vec::new();
    let mut pdfs = Vec::new();
    let mut q6_at_6 = Vec::new();
    for (k, e0) in ["0.93", "0.84"].iter().enumerate() {
        let mut series = Vec::new();
        let central = material_runs(r, &format!("smooth-e{e0}")).first().map(|&(run, top)| (run, top));
        let mut cases: Vec<(f64, &Run, bool)> =
            SHEAR_RATES.iter().filter_map(|&g| Some((g, r.run(&format!("fig6-gamma{g}-e{e0}"))?, true))).collect();
        if let Some((run, top)) = central {
            cases.push((4.0, run, top));
        }
        cases.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (j, (gamma, run, top)) in cases.iter().enumerate() {
            let signal = window(&run.stress, run.window_start(), *top);
            let bins = ((signal.len() as f64).sqrt().ceil() as usize).clamp(5, 60);
            let mark = if k == 0 { Mark::Line } else { Mark::Dashed };
            series.push(Series::new(
                format!("γ = {gamma} s⁻¹"),
                PALETTE[j],
                mark,
                crate::observe::distribution::density(&signal, bins),
            ));
            rows.push(vec![
                format!("smooth e0 {e0}"),
                format!("{gamma}"),
                q6_plateau(run).map_or("–".into(), |p| Measure::one(p).text()),
                solid_plateau(run).map_or("–".into(), |p| Measure::one(p).text()),
                melts(run).unwrap_or("–").to_string(),
                plate_stress(&signal).best_fit.map_or("–".into(), |f| f.name().into()),
            ]);
            if *gamma == 6.0 {
                q6_at_6.push(Series::new(format!("e0 {e0}"), PALETTE[k], Mark::Line, q6_series(run)));
            }
        }
        pdfs.push(Panel::log_plot(
            format!("PDF of P* beside the crystal, e0 {e0}"),
            "P*",
            "probability density",
            series,
        ));
    }
    if rows.is_empty() {
        return Ok(());
    }
    r.table(
        "Figs. 6–7: shear rates",
        "Smooth spheres from the first replica's crystal at four shear rates, V0 held at 0.082 m/s (U at 4 s⁻¹: with V0 = U hard spheres have no scale of their own, and t*, V* and P* would not depend on γ); t* = 150, the second half. Q6 and the solid-like share in the start's crystal slab.",
        &["material", "γ (1/s)", "Q6", "solid-like share", "the crystal", "PDF beside the crystal"],
        rows,
    );
    let melt = r.run("fig6-gamma6-e0.84");
    r.claim(Claim::new(
        "fig. 7",
        "smooth e0 0.84 at γ = 6 s⁻¹: the ordered structure disappears",
        statements::MELTS,
        one(melt, |run| melts(run).map(str::to_string)),
        "one run from r1's crystal, t* = 150".into(),
    ));
    for g in [0.25, 1.72] {
        for e0 in ["0.93", "0.84"] {
            r.claim(Claim::new(
                "fig. 6",
                &format!("smooth e0 {e0} at γ = {g} s⁻¹: solid and quasi-fluid coexist"),
                statements::SMOOTH_KEEPS,
                one(r.run(&format!("fig6-gamma{g}-e{e0}")), |run| melts(run).map(str::to_string)),
                "one run from r1's crystal, t* = 150".into(),
            ));
        }
    }
    let mut panels = pdfs;
    panels.push(Panel::plot("Fig. 7: Q6 in the start's crystal slab at γ = 6 s⁻¹", "t*", "Q6", q6_at_6));
    r.figure(
        "fig6.png",
        "Figs. 6–7: smooth spheres from the first replica's crystal at four shear rates (V0 0.082 m/s): the PDF of P* on the plate beside the crystal over the second half for e0 0.93 and e0 0.84, and Q6 at γ = 6 s⁻¹ (fig. 7)".into(),
        2,
        &panels,
    )
}

/// A sawtooth whose period steps from 0.4 to 0.56 (t*) half way (the paper's fig.
/// 9a), sampled every 0.01 over 20.
pub(super) fn sawtooth() -> (Vec<f64>, Vec<f64>, f64) {
    let dt = 0.01;
    let mut phase = 0.0;
    let (mut t, mut x) = (Vec::new(), Vec::new());
    for k in 0..2000 {
        let time = k as f64 * dt;
        let period = if time < 10.0 { 0.4 } else { 0.56 };
        phase += dt / period;
        t.push(time);
        x.push(2.0 * (phase - phase.floor()) - 1.0);
    }
    (t, x, dt)
}

/// Fig. 9's test of the transform: a sawtooth whose period steps, and its
/// scalogram; how long its ridge holds its scale before the step.
fn test_signal() -> (Vec<Panel>, Option<(f64, f64)>) {
    let (t, x, dt_saw) = sawtooth();
    let (saw_panel, saw_ridge) = scalogram(&t, &x, dt_saw, "(b) its transform: the ridge steps at t* = 10");
    let saw = ridge_persistence(&saw_ridge[..1000]);
    let signal = t.iter().copied().zip(x.iter().copied()).skip(800).take(400).collect();
    let panels = vec![
        Panel::plot(
            "(a) test signal: a sawtooth whose period steps 0.4 → 0.56 at t* = 10",
            "t*",
            "signal",
            vec![Series::new("", PALETTE[1], Mark::Line, signal)],
        ),
        saw_panel,
    ];
    (panels, saw)
}

/// Figs. 8–9: the spectrum and the Morlet transform of P* on the plate beside the
/// crystal, smooth e0 0.93 against rough steel (first replicas).
pub(super) fn periodicity(r: &mut Report) -> Result<(), StudyError> {
    let (Some(&(smooth, smooth_top)), Some(&(steel, steel_top))) =
        (material_runs(r, "smooth-e0.93").first(), material_runs(r, "steel").first())
    else {
        return Ok(());
    };
    let (mut scalograms, saw) = test_signal();
    let mut spectra = Vec::new();
    let mut spectrum_row = |run: &Run,
                            top: bool,
                            label: &str,
                            panels: [&str; 2],
                            claims: (&'static str, statements::Paper, bool)| {
        let [panel, scalogram_panel] = panels;
        let dt = run.spec.observe.stress_bin_t_star;
        let (t_star, signal) = window_signal(run, top);
        let m = signal.len() / 2;
        // white noise: the periodogram is exponential, so its largest of m values
        // over its median is about ln m / ln 2
        let white = (m as f64).ln() / std::f64::consts::LN_2;
        let spectrum = dominant_frequency(&signal, dt);
        if let Some(Spectrum { power, .. }) = &spectrum {
            spectra.push(Panel::log_plot(
                format!("{panel} Fourier spectrum of P* beside the crystal, {label}"),
                "f* (cycles per unit t*)",
                "power",
                vec![Series::new("", PALETTE[1], Mark::Line, power.clone())],
            ));
        }
        let prominence = spectrum.as_ref().map(|s| (s.prominence / white, s.dominant));
        let (figure, paper, periodic) = claims;
        let (scal, ridge) =
            scalogram(&t_star, &signal, dt, &format!("{scalogram_panel} |C(a, b)| of P* beside the crystal, {label}"));
        scalograms.push(scal);
        (prominence, ridge_persistence(&ridge), figure, paper, periodic)
    };
    let rows = [
        spectrum_row(
            smooth,
            smooth_top,
            "smooth e0 0.93",
            ["(a)", "(c)"],
            ("figs. 8a, 9b", statements::PERIODIC, true),
        ),
        spectrum_row(steel, steel_top, "rough steel", ["(b)", "(d)"], ("figs. 8b, 9c", statements::WHITE, false)),
    ];
    for (prominence, ridge, figure, paper, periodic) in rows {
        let what = if periodic { "smooth e0 0.93" } else { "rough steel" };
        r.claim(Claim::new(
            figure,
            &format!("{what}: spectrum of P* beside the crystal (its largest line over the median power, in units of white noise's largest, ln m / ln 2)"),
            paper,
            prominence.map_or(Ours::Missing("no spectrum".into()), |p| Ours::Number(Measure { mean: p.0, error: f64::NAN, runs: 1 })),
            format!(
                "first replica, second half; the largest line at f* = {}; the ridge of its transform holds its scale (within 10 %) for {} of the time (the test sawtooth: {})",
                prominence.map_or("–".into(), |p| fixed(p.1, 3)),
                ridge.map_or("–".into(), |r| format!("{:.0} %", 100.0 * r.1)),
                saw.map_or("–".into(), |s| format!("{:.0} %", 100.0 * s.1))
            ),
        ));
    }
    r.figure(
        "fig8.png",
        "Fig. 8: power spectra of P* on the plate beside the crystal over the second half: (a) smooth e0 0.93, (b) rough steel (first replicas)".into(),
        2,
        &spectra,
    )?;
    r.figure(
        "fig9.png",
        "Fig. 9: complex Morlet wavelet modulus (ω0 = 5), scales in t*: (a) the test sawtooth around its step and (b) its transform, whose ridge moves at the step; (c) P* beside the crystal of smooth e0 0.93 and (d) of rough steel (mean removed)".into(),
        2,
        &scalograms,
    )
}

/// Figs. 10–11: gravity, the bottom plate fixed and the top at γ = 13 s⁻¹.
pub(super) fn gravity(r: &mut Report) -> Result<(), StudyError> {
    for (name, fig, label) in
        [("fig10-gravity-smooth", "10", "smooth e0 0.93"), ("fig11-gravity-rough", "11", "rough e0 0.93, μ 0.123")]
    {
        let Some(run) = r.run(name) else { continue };
        let sigma = run.spec.scene.diameter;
        let lx = run.summary.scene.lx;
        let mean = by_layers(&run.profile_mean(run_half_t_star(run)), sigma / lx);
        // the thickness of the layers that flow (V*x above 0.05), in σ
        let flowing: f64 = mean.iter().filter(|l| l.vx_star.is_some_and(|v| v > 0.05)).count() as f64;
        let measured = format!("one run from r1's crystal, t* = {}", fixed(run.summary.t_star.unwrap_or(f64::NAN), 0));
        r.claim(Claim::new(
            &format!("fig. {fig}"),
            &format!("{label}: the bed settles within t* ≈ {}", if fig == "10" { 3 } else { 2 }),
            if fig == "10" { statements::SETTLES_SMOOTH } else { statements::SETTLES_ROUGH },
            settling_t_star(run).map_or(Ours::Missing("no fall".into()), |t| {
                Ours::Number(Measure { mean: t, error: f64::NAN, runs: 1 })
            }),
            format!("{measured}: t* of 90 % of the fall in potential energy"),
        ));
        if fig == "10" {
            r.claim(Claim::new(
                "fig. 10",
                "smooth: 3–4 layers flow over the settled solid (layers with V*x > 0.05)",
                statements::FLOWING_LAYERS,
                Ours::Number(Measure { mean: flowing, error: f64::NAN, runs: 1 }),
                format!("{measured}, the second half, by the particles' layers"),
            ));
            let (q6, bonds) = slab_q6(&run.final_state, sigma, [0.1, 0.2]);
            r.claim(Claim::new(
                "fig. 10",
                &format!("smooth: Q6 in 0.1 < Z* < 0.2 at the end ({bonds} bonds; the paper: N0 ≈ 2550)"),
                statements::GRAVITY_Q6,
                q6.map_or(Ours::Missing("no bonds".into()), |q| {
                    Ours::Number(Measure { mean: q, error: f64::NAN, runs: 1 })
                }),
                measured.clone(),
            ));
        }
        r.claim(Claim::new(
            &format!("fig. {fig}"),
            &format!("{label}: PDF of P* on the bottom plate"),
            statements::EXPONENTIAL,
            one(Some(run), |run| family(run, false)),
            format!("{measured}, the second half"),
        ));
        let (_, bottom) = window_signal(run, false);
        r.claim(Claim::new(
            "sec. 4",
            &format!("{label}: the largest P* on the bottom plate over its mean (the paper's conclusion for its gravity runs)"),
            statements::PEAK_BOTTOM,
            number(Some(run), |_| peak_over_mean(&bottom)),
            format!("{measured}, the second half, whole plate, largest over mean in each fifth"),
        ));
        let [series, pdf] = stress_panels(run, false, ["(c)", "(d)"]);
        r.figure(
            &format!("fig{fig}.png"),
            format!("Fig. {fig}: gravity, bottom plate fixed, top plate at γ = 13 s⁻¹, {label}, from the first replica's crystal: (a) Y*–Z* projection at the end, (b) V*x by layer over the second half, (c) bottom-plate P* and (d) its PDF"),
            2,
            &[
                projection_panel(&run.final_state, "(a) projection at the end"),
                profile_panel("(b) V*x by layer", "V*x", |r| r.vx_star, &[("second half", mean)]),
                series,
                pdf,
            ],
        )?;
    }
    Ok(())
}

/// Fig. 12: the top plate under a constant load.
pub(super) fn load(r: &mut Report) -> Result<(), StudyError> {
    let Some(run) = r.run("fig12-load-400N") else { return Ok(()) };
    let samples = window_signal(run, false).1.len();
    let free = run.summary.free_times.map_or(f64::NAN, |f| f.shorter_than_contact);
    let status = run.summary.status.name();
    let testable = run.summary.status == Status::Succeeded && samples >= 500 && free < 0.5;
    r.claim(Claim::new(
        "fig. 12",
        "under a constant load of 400 N the bottom-plate PDF is as at fixed volume",
        statements::GAUSSIAN,
        if testable {
            one(Some(run), |run| family(run, false))
        } else {
            Ours::Missing(format!(
                "untestable with hard spheres: {status}, {samples} stress samples, {:.0} % of free times shorter than the Hertz contact",
                100.0 * free
            ))
        },
        format!("one run from r1's crystal, t* = {}", fixed(run.summary.t_star.unwrap_or(f64::NAN), 2)),
    ));
    let mut panels = Vec::new();
    for (name, titles) in
        [("fig12-load-400N", ["(a) 400 N", "(b) 400 N"]), ("probe-load-0.1N", ["(c) 0.1 N", "(d) 0.1 N"])]
    {
        if let Some(run) = r.run(name) {
            panels.extend(stress_panels(run, false, titles));
        }
    }
    r.figure(
        "fig12.png",
        format!("Fig. 12: top plate under a constant load on a spring, bottom plate fixed, smooth e0 0.84, γ = 4 s⁻¹, from the first replica's crystal: bottom-plate P* and its PDF (a, b) under the paper's 400 N ({samples} samples in the second half), (c, d) under 0.1 N"),
        2,
        &panels,
    )
}

/// Fig. 1: free times against the contact duration.
pub(super) fn free_times(r: &mut Report) -> Result<(), StudyError> {
    let Some(&(run, _)) = material_runs(r, "smooth-e0.93").first() else { return Ok(()) };
    let shorter = run.summary.free_times.map_or(f64::NAN, |f| f.shorter_than_contact);
    let mean = run.summary.free_times.map_or(f64::NAN, |f| f.mean);
    r.claim(Claim::new(
        "fig. 1",
        "share of free times shorter than the contact duration",
        statements::SHORT_FREE_TIMES,
        Ours::Number(Measure { mean: shorter, error: f64::NAN, runs: 1 }),
        "smooth e0 0.93 from r1's crystal, second half; each free time against the Hertz duration of the impact that ends it".into(),
    ));
    // glass's Hertz duration at the plates' relative speed 2U, over the mean free time
    let contact = hertz_duration(run) / mean;
    let top = run.free_times.iter().map(|p| p.1).fold(0.0, f64::max);
    r.figure(
        "fig1.png",
        format!(
            "Fig. 1: PDF of free times τ over their mean τm = {} ms, smooth e0 0.93, γ = 4 s⁻¹, second half; the vertical line is the Hertz contact duration at an impact speed of 2U, {} τm",
            fixed(1e3 * mean, 3),
            fixed(contact, 4)
        ),
        1,
        &[Panel::log_plot(
            "PDF of free times",
            "τ/τm",
            "probability density",
            vec![
                Series::new("free times", PALETTE[1], Mark::Dots, run.free_times.clone()),
                Series::new("contact duration", PALETTE[0], Mark::Line, vec![(contact, 1e-6 * top.max(1e-300)), (contact, top)]),
            ],
        )],
    )
}

/// The Hertz contact duration of two of the run's spheres meeting at 2U.
fn hertz_duration(run: &Run) -> f64 {
    let m = &run.spec.material;
    let mass = run.summary.scene.particle_mass;
    let hertz =
        crate::observe::free_times::Hertz::new(mass, run.spec.scene.diameter, m.youngs_modulus, m.poisson_ratio);
    hertz.duration(2.0 * run.summary.scene.plate_speed, false)
}
