//! The paper study, `granflow study paper`: Jalali et al. (2002) run the paper's own
//! way (an ordering run from random, then every figure's case restarted from its
//! final state; the specs are `examples/paper/*.json`), and a report, `README.md`
//! with its figures, that sets each quantitative statement of the paper beside ours
//! with an error bar.
//!
//! Error bars are standard errors of block means over the averaging window (the
//! second half of each run, five blocks): the runs restart from one state, so
//! independent seeds would all share it.

use std::collections::BTreeMap;
use std::path::Path;

use super::analysis::{
    dominant_frequency, fixed, peak_over_mean, pm, q6_plateau, q6_series, ridge_persistence, rigid_band,
    run_half_t_star, settling_t_star, slab_q6, structure, window_signal, Spectrum,
};
use super::figures::{tick, Mark, Panel, Series, PALETTE};
use super::readback::{read_run, Run};
use super::report::{markdown, Report};
use super::{Case, Ended, StudyError};
use crate::observe::{distribution, wavelet};
use crate::scene::Snapshot;
use crate::spec::{InitialSpec, JobSpec, Until};
use crate::store::results::write_atomic;

/// The cases, in the order they are reported and run: the paper's figures, each
/// restarted from the final state of `order`, then the probes of section "Why ours
/// differs".
pub(super) const SPECS: &[(&str, &str)] = &[
    ("order", include_str!("../../examples/paper/order.json")),
    ("fig4-steel", include_str!("../../examples/paper/fig4-steel.json")),
    ("fig4-glass", include_str!("../../examples/paper/fig4-glass.json")),
    ("fig6-gamma0.25-e0.93", include_str!("../../examples/paper/fig6-gamma0.25-e0.93.json")),
    ("fig6-gamma0.25-e0.84", include_str!("../../examples/paper/fig6-gamma0.25-e0.84.json")),
    ("fig6-gamma1.72-e0.93", include_str!("../../examples/paper/fig6-gamma1.72-e0.93.json")),
    ("fig6-gamma1.72-e0.84", include_str!("../../examples/paper/fig6-gamma1.72-e0.84.json")),
    ("fig6-gamma4-e0.93", include_str!("../../examples/paper/fig6-gamma4-e0.93.json")),
    ("fig6-gamma4-e0.84", include_str!("../../examples/paper/fig6-gamma4-e0.84.json")),
    ("fig6-gamma6-e0.93", include_str!("../../examples/paper/fig6-gamma6-e0.93.json")),
    ("fig6-gamma6-e0.84", include_str!("../../examples/paper/fig6-gamma6-e0.84.json")),
    ("fig10-gravity-smooth", include_str!("../../examples/paper/fig10-gravity-smooth.json")),
    ("fig11-gravity-rough", include_str!("../../examples/paper/fig11-gravity-rough.json")),
    ("fig12-load-400N", include_str!("../../examples/paper/fig12-load-400N.json")),
    // probes into why ours differs
    ("probe-measurement", include_str!("../../examples/paper/probe-measurement.json")),
    ("probe-measurement-steel", include_str!("../../examples/paper/probe-measurement-steel.json")),
    ("probe-measurement-glass", include_str!("../../examples/paper/probe-measurement-glass.json")),
    ("probe-v0-0.1U", include_str!("../../examples/paper/probe-v0-0.1U.json")),
    ("probe-v0-10U", include_str!("../../examples/paper/probe-v0-10U.json")),
    ("probe-v0-scaled-gamma1.72", include_str!("../../examples/paper/probe-v0-scaled-gamma1.72.json")),
    ("probe-glass-beta0.5", include_str!("../../examples/paper/probe-glass-beta0.5.json")),
    ("order-phi0.54", include_str!("../../examples/paper/order-phi0.54.json")),
    ("route-phi0.54", include_str!("../../examples/paper/route-phi0.54.json")),
    ("layered-phi0.54", include_str!("../../examples/paper/layered-phi0.54.json")),
    ("contrast-phi0.5-smooth", include_str!("../../examples/paper/contrast-phi0.5-smooth.json")),
    ("contrast-phi0.5-glass", include_str!("../../examples/paper/contrast-phi0.5-glass.json")),
    ("probe-gravity-tc2us", include_str!("../../examples/paper/probe-gravity-tc2us.json")),
    ("probe-gravity-no-tc", include_str!("../../examples/paper/probe-gravity-no-tc.json")),
    ("probe-load-0.1N", include_str!("../../examples/paper/probe-load-0.1N.json")),
    ("probe-load-1N", include_str!("../../examples/paper/probe-load-1N.json")),
    ("probe-load-10N", include_str!("../../examples/paper/probe-load-10N.json")),
    ("probe-load-100N", include_str!("../../examples/paper/probe-load-100N.json")),
    ("probe-load-400N-fine", include_str!("../../examples/paper/probe-load-400N-fine.json")),
    ("probe-gravity-load", include_str!("../../examples/paper/probe-gravity-load.json")),
];

/// Particles of the reduced cell that `--quick` runs (the pipeline's check in CI).
pub(super) const QUICK_PARTICLES: u64 = 700;

/// The study's cases; `quick` shrinks every one to a cell of 700 particles and a few
/// units of t*, to check the pipeline, not the physics.
pub fn cases(quick: bool) -> Result<Vec<Case>, StudyError> {
    SPECS
        .iter()
        .map(|(name, text)| {
            let mut spec = JobSpec::from_json(text)
                .map_err(|e| StudyError::Case { case: name.to_string(), message: e.to_string() })?;
            if quick {
                shrink(&mut spec);
            }
            Ok(Case { name: name.to_string(), spec })
        })
        .collect()
}

fn shrink(spec: &mut JobSpec) {
    let s = &mut spec.scene;
    let ratio = QUICK_PARTICLES as f64 / s.particles as f64;
    s.particles = QUICK_PARTICLES;
    // the same hemisphere spacing and load per area on the smaller plates
    s.wall_spheres_per_side = ((s.wall_spheres_per_side as f64) * ratio.sqrt()).round() as u32;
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
    // a guard against a hang, with room for a loaded machine (idle, each case takes
    // seconds)
    spec.run.max_wall_seconds = Some(120.0);
}

/// The stress series of one plate, and its histogram with the two fits.
fn stress_panels(run: &Run, top: bool, title: &str) -> [Panel; 2] {
    let plate = if top { "top" } else { "bottom" };
    let series: Vec<(f64, f64)> =
        run.stress.iter().map(|r| (r.t_star, if top { r.p_star_top } else { r.p_star_bottom })).collect();
    let (_, window) = window_signal(run, top);
    [
        Panel::plot(
            format!("{title}: P* on the {plate} plate"),
            "t*",
            "P*",
            vec![Series::new("", PALETTE[1], Mark::Line, series)],
        ),
        pdf_panel(&window, &format!("{title}: PDF of {plate} P*, t* > {}", tick(&run_half_t_star(run)))),
    ]
}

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

fn phi(r: &crate::job::ProfileRow) -> Option<f64> {
    Some(r.solid_fraction)
}

fn vx(r: &crate::job::ProfileRow) -> Option<f64> {
    r.vx_star
}

fn q6_layer(r: &crate::job::ProfileRow) -> Option<f64> {
    r.q6
}

/// Wavelet modulus of a centred window, 48 log scales from 2 bins to a quarter of it.
fn scalogram(times: &[f64], signal: &[f64], dt: f64, unit: &str, caption: &str) -> (Panel, Vec<f64>) {
    let mean = signal.iter().sum::<f64>() / signal.len().max(1) as f64;
    let centred: Vec<f64> = signal.iter().map(|x| x - mean).collect();
    let span = signal.len() as f64 * dt;
    let scales = wavelet::log_scales(2.0 * dt, (0.25 * span).max(4.0 * dt), 48);
    let modulus = wavelet::modulus(&centred, dt, &scales);
    let ridge = wavelet::ridge(&modulus, &scales);
    (Panel::Scalogram { caption: caption.into(), unit: unit.into(), times: times.to_vec(), scales, modulus }, ridge)
}

/// A sawtooth whose period steps from 0.02 s to 0.028 s half way (the paper's
/// fig. 9a), sampled every 0.5 ms over 1 s.
fn sawtooth() -> (Vec<f64>, Vec<f64>, f64) {
    let dt = 5e-4;
    let mut phase = 0.0;
    let (mut t, mut x) = (Vec::new(), Vec::new());
    for k in 0..2000 {
        let time = k as f64 * dt;
        let period = if time < 0.5 { 0.02 } else { 0.028 };
        phase += dt / period;
        t.push(time);
        x.push(2.0 * (phase - phase.floor()) - 1.0);
    }
    (t, x, dt)
}

fn fit_line(run: &Run, top: bool) -> String {
    let plate = if top { "top" } else { "bottom" };
    let get = |k: &str| run.number(&["stress", plate, k]).unwrap_or(f64::NAN);
    let ll = |family: &str| run.number(&["stress", plate, family, "log_likelihood"]).unwrap_or(f64::NAN);
    let ks = |family: &str| run.number(&["stress", plate, family, "ks"]).unwrap_or(f64::NAN);
    let best = run.text(&["stress", plate, "best_fit"]).unwrap_or("–");
    format!(
        "{best} (ln L per sample: Gaussian {}, exponential {}; KS {} / {}); mean P* {}, std {}",
        fixed(ll("gaussian"), 3),
        fixed(ll("exponential"), 3),
        fixed(ks("gaussian"), 3),
        fixed(ks("exponential"), 3),
        fixed(get("mean"), 2),
        fixed(get("std"), 2)
    )
}

/// Agreement in words, for a family the paper names.
fn family_verdict(run: &Run, top: bool, paper: &str) -> String {
    let plate = if top { "top" } else { "bottom" };
    match run.text(&["stress", plate, "best_fit"]) {
        Some(f) if f == paper => "agrees".into(),
        Some(_) => "differs".into(),
        None => "no result".into(),
    }
}

/// Writes the report of the runs in `runs` into `out`: `README.md` and `figures/`.
pub fn report(runs_dir: &Path, out: &Path, ended: &Ended, quick: bool) -> Result<(), StudyError> {
    let mut runs = BTreeMap::new();
    for (name, _) in SPECS {
        if let Ok(run) = read_run(&runs_dir.join(name)) {
            runs.insert(name.to_string(), run);
        }
    }
    let mut r = Report::new(&runs);
    start(&mut r)?;
    rough(&mut r)?;
    smooth(&mut r)?;
    shear_rates(&mut r)?;
    periodicity(&mut r)?;
    gravity(&mut r)?;
    load(&mut r)?;
    free_times(&mut r)?;
    super::probes::all(&mut r);
    let figures = out.join("figures");
    std::fs::create_dir_all(&figures).map_err(super::io(&figures))?;
    for (file, _, png) in &r.figures {
        write_atomic(&figures, file, png).map_err(super::io(&figures))?;
    }
    let text = markdown(&r, ended, quick, out);
    write_atomic(out, "README.md", text.as_bytes()).map_err(super::io(out))
}

fn start(r: &mut Report) -> Result<(), StudyError> {
    let Some(order) = r.run("order") else { return Ok(()) };
    let state = &order.final_state;
    let sigma = order.spec.scene.diameter;
    let upper = slab_q6(state, sigma, [0.01, 0.2]);
    let lower = slab_q6(state, sigma, [-0.2, -0.01]);
    let plateau = q6_plateau(order);
    r.row(
        "Q6 of the ordered region 0.01 ≤ Z* ≤ 0.2 at t* = 0 (after the ordering run)",
        "0.5712",
        format!(
            "{} ({} bonds); plateau of the ordering run over its second half {}; the mirror region −0.2 ≤ Z* ≤ −0.01: {}",
            fixed(upper.0.unwrap_or(f64::NAN), 3),
            upper.1,
            plateau.map_or("–".into(), pm),
            fixed(lower.0.unwrap_or(f64::NAN), 3)
        ),
        if upper.0.is_some_and(|q| (q - 0.5712).abs() < 0.02) { "agrees" } else { "differs" },
    );
    let s = structure(state, sigma, [0.01, 0.2]);
    r.row(
        "structure of the ordered region",
        "cuboctahedral (fcc) symmetry: Q6 0.574",
        format!(
            "{} particles: mean local q4 {}, q6 {} (fcc 0.191, 0.575; hcp 0.097, 0.485); {} bonds < 1.2σ each, {} to the layer above (3 in close-packed stacking); {:.0} % fcc-like, {:.0} % hcp-like",
            s.particles,
            fixed(s.q4, 3),
            fixed(s.q6, 3),
            fixed(s.bonds, 1),
            fixed(s.above, 2),
            100.0 * s.fcc_like,
            100.0 * s.hcp_like
        ),
        "see findings",
    );
    // the ordering run's last profile is of its final state: every figure's t* = 0
    let initial = order.profile_at(order.q6.last().map_or(0.0, |q| q.t_star));
    let ordered_layers: Vec<f64> = initial.iter().filter(|l| l.q6.is_some_and(|q| q > 0.4)).map(|l| l.z_star).collect();
    let (first, last) =
        (ordered_layers.first().copied().unwrap_or(f64::NAN), ordered_layers.last().copied().unwrap_or(f64::NAN));
    let ordered = slab_q6(state, sigma, [first, last]);
    r.row(
        "where the order forms",
        "at the upper or the lower plate, depending on the hemisphere arrays",
        format!(
            "layers (1 mm) with Q6 > 0.4 at t* = 0: {} of {}, from Z* = {} to {}; Q6 over that whole range {} ({} bonds)",
            ordered_layers.len(),
            initial.len(),
            fixed(first, 3),
            fixed(last, 3),
            fixed(ordered.0.unwrap_or(f64::NAN), 3),
            ordered.1
        ),
        "see figure 3",
    );
    let q6_run = q6_series(order);
    let curves = [("t* = 0 (end of the ordering run)", initial.clone())];
    r.figure(
        "fig3.png",
        "Fig. 3: the start of every figure's run, the final state of the ordering run (smooth e0 0.93, γ = 4 s⁻¹, t* = 150 from random at φ = 0.568): (a) Y*–Z* projection, (b) solid fraction, (c) V*x, (d) Q6 of each layer's neighbour shells, (e) Q6 in 0.01 ≤ Z* ≤ 0.2 during the ordering run".into(),
        3,
        &[
            projection_panel(state, "(a) projection onto Y*–Z* at t* = 0"),
            profile_panel("(b) solid fraction", "solid fraction", phi, &curves),
            profile_panel("(c) streamwise velocity", "Vx*", vx, &curves),
            profile_panel("(d) Q6 by layer", "Q6", q6_layer, &curves),
            Panel::plot("(e) ordering run: Q6 in 0.01 ≤ Z* ≤ 0.2", "t*", "Q6", vec![Series::new("", PALETTE[1], Mark::Line, q6_run)]),
        ],
    )
}

fn rough(r: &mut Report) -> Result<(), StudyError> {
    let (Some(steel), Some(glass)) = (r.run("fig4-steel"), r.run("fig4-glass")) else { return Ok(()) };
    for (run, material, paper) in
        [(steel, "steel (e0 0.93, μ 0.123)", "0.414"), (glass, "glass (e0 0.84, μ 0.41)", "0.422")]
    {
        let plateau = q6_plateau(run);
        let start = run.q6.first().and_then(|q| q.q6).unwrap_or(f64::NAN);
        let verdict = match plateau {
            Some((m, se)) if (m - paper.parse::<f64>().unwrap_or(0.0)).abs() <= 2.0 * se + 0.01 => "agrees",
            Some(_) => "differs",
            None => "no result",
        };
        r.row(
            &format!("fig. 4a: Q6 plateau of rough {material}, γ = 4 s⁻¹"),
            paper,
            format!("{} → {} (block mean over the second half)", fixed(start, 3), plateau.map_or("–".into(), pm)),
            verdict,
        );
        r.row(
            &format!("fig. 4b–c: PDF of top P*, rough {material}"),
            "Gaussian",
            fit_line(run, true),
            &family_verdict(run, true, "gaussian"),
        );
        r.row(&format!("PDF of bottom P*, rough {material}"), "(not shown)", fit_line(run, false), "–");
    }
    let curves = |f: fn(&Run) -> Vec<crate::job::ProfileRow>| [("steel", f(steel)), ("glass", f(glass))];
    let mean = |run: &Run| run.profile_mean(run_half_t_star(run));
    let [steel_series, steel_pdf] = stress_panels(steel, true, "(b) steel");
    let [glass_series, glass_pdf] = stress_panels(glass, true, "(c) glass");
    r.figure(
        "fig4.png",
        "Fig. 4: rough spheres from the ordered start, γ = 4 s⁻¹: (a) Q6 in 0.01 ≤ Z* ≤ 0.2, (b) steel (e0 0.93, μ 0.123) and (c) glass (e0 0.84, μ 0.41) top-plate P* and its PDF over the second half with both fits, (d) V*x and (e) solid fraction averaged over the second half".into(),
        2,
        &[
            Panel::plot(
                "(a) Q6 in 0.01 ≤ Z* ≤ 0.2",
                "t*",
                "Q6",
                vec![
                    Series::new("steel", PALETTE[0], Mark::Line, q6_series(steel)),
                    Series::new("glass", PALETTE[1], Mark::Line, q6_series(glass)),
                ],
            ),
            steel_series,
            steel_pdf,
            glass_series,
            glass_pdf,
            profile_panel("(d) streamwise velocity", "Vx*", vx, &curves(mean)),
            profile_panel("(e) solid fraction", "solid fraction", phi, &curves(mean)),
        ],
    )
}

fn smooth(r: &mut Report) -> Result<(), StudyError> {
    let (Some(a), Some(b)) = (r.run("fig6-gamma4-e0.93"), r.run("fig6-gamma4-e0.84")) else { return Ok(()) };
    for (run, e0) in [(a, "0.93"), (b, "0.84")] {
        r.row(
            &format!("fig. 5a–b: PDF of top P*, smooth e0 {e0}"),
            "exponential",
            fit_line(run, true),
            &family_verdict(run, true, "exponential"),
        );
        r.row(
            &format!("fig. 5e–f: PDF of bottom P*, smooth e0 {e0}"),
            "Gaussian",
            fit_line(run, false),
            &family_verdict(run, false, "gaussian"),
        );
        let (_, top) = window_signal(run, true);
        let peaks = peak_over_mean(&top);
        let verdict = match peaks {
            Some((m, _)) if m > 4.0 => "agrees",
            Some(_) => "differs",
            None => "no result",
        };
        r.row(
            &format!("largest peaks of top P* over the mean, smooth e0 {e0}"),
            "about 5 (experiments: about 10)",
            format!("{} (largest over mean in each fifth of the second half)", peaks.map_or("–".into(), pm)),
            verdict,
        );
    }
    let mean = |run: &Run| run.profile_mean(run_half_t_star(run));
    let curves = [("e0 0.93", mean(a)), ("e0 0.84", mean(b))];
    let [a_top, a_top_pdf] = stress_panels(a, true, "(a) e0 0.93");
    let [b_top, b_top_pdf] = stress_panels(b, true, "(b) e0 0.84");
    let [a_bottom, a_bottom_pdf] = stress_panels(a, false, "(e) e0 0.93");
    let [b_bottom, b_bottom_pdf] = stress_panels(b, false, "(f) e0 0.84");
    r.figure(
        "fig5.png",
        "Fig. 5: smooth spheres from the ordered start, γ = 4 s⁻¹: top-plate P* and its PDF for (a) e0 0.93 and (b) e0 0.84; (c) V*x and (d) solid fraction over the second half; bottom-plate P* and its PDF for (e) e0 0.93 and (f) e0 0.84".into(),
        2,
        &[
            a_top,
            a_top_pdf,
            b_top,
            b_top_pdf,
            profile_panel("(c) streamwise velocity", "Vx*", vx, &curves),
            profile_panel("(d) solid fraction", "solid fraction", phi, &curves),
            a_bottom,
            a_bottom_pdf,
            b_bottom,
            b_bottom_pdf,
        ],
    )
}

fn shear_rates(r: &mut Report) -> Result<(), StudyError> {
    let rates = ["0.25", "1.72", "4", "6"];
    let mut pdfs = Vec::new();
    let mut profiles = Vec::new();
    for (k, e0) in ["0.93", "0.84"].iter().enumerate() {
        let mut pdf_series = Vec::new();
        let mut vx_curves = Vec::new();
        for (j, g) in rates.iter().enumerate() {
            let Some(run) = r.run(&format!("fig6-gamma{g}-e{e0}")) else { continue };
            let (_, top) = window_signal(run, true);
            let bins = ((top.len() as f64).sqrt().ceil() as usize).clamp(5, 60);
            let mark = if k == 0 { Mark::Line } else { Mark::Dashed };
            pdf_series.push(Series::new(format!("γ = {g} s⁻¹"), PALETTE[j], mark, distribution::density(&top, bins)));
            let mean = run.profile_mean(run_half_t_star(run));
            let plateau = q6_plateau(run);
            let lz_layers = mean.len();
            r.row(
                &format!("fig. 6: γ = {g} s⁻¹, smooth e0 {e0}"),
                if *g == "6" && *e0 == "0.84" {
                    "phase coexistence lost: no solid, Gaussian PDF (fig. 7: Q6 falls)"
                } else {
                    "solid and fluid coexist, stick–slip"
                },
                format!(
                    "Q6 plateau {}; top PDF {}; widest rigid band {} of {} layers",
                    plateau.map_or("–".into(), pm),
                    run.text(&["stress", "top", "best_fit"]).unwrap_or("–"),
                    rigid_band(&mean),
                    lz_layers
                ),
                "see findings",
            );
            vx_curves.push((format!("γ = {g} s⁻¹"), mean));
        }
        let named: Vec<(&str, Vec<crate::job::ProfileRow>)> =
            vx_curves.iter().map(|(n, m)| (n.as_str(), m.clone())).collect();
        profiles.push(profile_panel(&format!("V*x over the second half, e0 {e0}"), "Vx*", vx, &named));
        pdfs.push(Panel::log_plot(format!("PDF of top P*, e0 {e0}"), "P*", "probability density", pdf_series));
    }
    let panels: Vec<Panel> = pdfs.into_iter().chain(profiles).collect();
    if !panels.is_empty() {
        r.figure(
            "fig6.png",
            "Fig. 6: smooth spheres from the ordered start at four shear rates: PDF of the top-plate P* over the second half for e0 0.93 and e0 0.84, and the V*x profiles".into(),
            2,
            &panels,
        )?;
    }
    let (Some(melt), Some(other)) = (r.run("fig6-gamma6-e0.84"), r.run("fig6-gamma6-e0.93")) else { return Ok(()) };
    let start = melt.q6.first().and_then(|q| q.q6).unwrap_or(f64::NAN);
    let plateau = q6_plateau(melt);
    r.row(
        "fig. 7: Q6 at γ = 6 s⁻¹, e0 0.84, μ = 0",
        "falls: the ordered structure disappears",
        format!("{} → {}", fixed(start, 3), plateau.map_or("–".into(), pm)),
        match plateau {
            Some((m, se)) if m < start - 3.0 * se - 0.02 => "agrees",
            Some(_) => "differs",
            None => "no result",
        },
    );
    r.figure(
        "fig7.png",
        "Fig. 7: Q6 in 0.01 ≤ Z* ≤ 0.2 at γ = 6 s⁻¹, smooth, from the ordered start (e0 0.84 as in the paper, e0 0.93 beside it)".into(),
        1,
        &[Panel::plot(
            "Q6 in 0.01 ≤ Z* ≤ 0.2, γ = 6 s⁻¹",
            "t*",
            "Q6",
            vec![
                Series::new("e0 0.84", PALETTE[0], Mark::Line, q6_series(melt)),
                Series::new("e0 0.93", PALETTE[1], Mark::Line, q6_series(other)),
            ],
        )],
    )
}

fn periodicity(r: &mut Report) -> Result<(), StudyError> {
    let (Some(smooth), Some(steel)) = (r.run("fig6-gamma4-e0.93"), r.run("fig4-steel")) else { return Ok(()) };
    let dt = smooth.spec.observe.stress_bin_t_star;
    let mut spectra = Vec::new();
    let mut scalograms = Vec::new();
    let (t, x, dt_saw) = sawtooth();
    let (saw_panel, saw_ridge) = scalogram(&t, &x, dt_saw, "s", "(a) sawtooth, period 0.02 → 0.028 s");
    let saw = ridge_persistence(&saw_ridge[..1000]);
    scalograms.push(Panel::plot(
        "(a) sawtooth signal",
        "t (s)",
        "signal",
        vec![Series::new("", PALETTE[1], Mark::Line, t.iter().copied().zip(x.iter().copied()).take(400).collect())],
    ));
    scalograms.push(saw_panel);
    for (run, label, paper_spectrum, paper_ridge) in [
        (
            smooth,
            "smooth e0 0.93",
            "periodic: a dominant frequency (fig. 8a)",
            "long-lived frequencies with slips (fig. 9b)",
        ),
        (steel, "rough steel", "white noise (fig. 8b)", "no long-lived frequency (fig. 9c)"),
    ] {
        let (t_star, top) = window_signal(run, true);
        if let Some(Spectrum { power, dominant, prominence }) = dominant_frequency(&top, dt) {
            r.row(
                &format!("fig. 8: spectrum of top P*, {label}"),
                paper_spectrum,
                format!(
                    "largest power at f* = {} ({} × the median power; for white noise of {} points the largest is about ln({}) ≈ {} × the mean)",
                    fixed(dominant, 3),
                    fixed(prominence, 1),
                    top.len(),
                    top.len() / 2,
                    fixed(((top.len() / 2) as f64).ln(), 1)
                ),
                "see findings",
            );
            spectra.push(Panel::log_plot(
                format!("Fourier spectrum of top P*, {label}"),
                "f* (cycles per unit t*)",
                "power",
                vec![Series::new("", PALETTE[1], Mark::Line, power)],
            ));
        }
        let (panel, ridge) =
            scalogram(&t_star, &top, dt, "t*", &format!("|C(a, b)| of top P*, {label} (mean removed)"));
        let kept = ridge_persistence(&ridge);
        r.row(
            &format!("fig. 9: wavelet ridge of top P*, {label}"),
            paper_ridge,
            kept.map_or("–".into(), |(a, share)| {
                format!(
                    "the ridge sits within 10 % of its most common scale a = {} t* for {:.0} % of the time (sawtooth: {:.0} % in its first half)",
                    fixed(a, 3),
                    100.0 * share,
                    100.0 * saw.map_or(0.0, |s| s.1)
                )
            }),
            "see findings",
        );
        scalograms.push(panel);
    }
    r.figure(
        "fig8.png",
        "Fig. 8: power spectra of the top-plate P* over the second half: (a) smooth e0 0.93 (fig. 5a's case), (b) rough steel (fig. 4b's case)".into(),
        2,
        &spectra,
    )?;
    r.figure(
        "fig9.png",
        "Fig. 9: complex Morlet wavelet modulus (ω0 = 5): the sawtooth test signal and its transform, then the top-plate P* of smooth e0 0.93 and of rough steel (mean removed)".into(),
        2,
        &scalograms,
    )
}

fn gravity(r: &mut Report) -> Result<(), StudyError> {
    for (name, fig, label) in
        [("fig10-gravity-smooth", "10", "smooth e0 0.93"), ("fig11-gravity-rough", "11", "rough e0 0.93, μ 0.123")]
    {
        let Some(run) = r.run(name) else { continue };
        let mean = run.profile_mean(run_half_t_star(run));
        let flowing = mean.iter().filter(|l| l.vx_star.is_some_and(|v| v > 0.05)).count();
        let layer = run.number(&["scene", "lz"]).unwrap_or(0.041) / mean.len().max(1) as f64;
        let sigma = run.spec.scene.diameter;
        let (q6, bonds) = slab_q6(&run.final_state, sigma, [0.1, 0.2]);
        let free = run.number(&["free_times", "shorter_than_contact"]).unwrap_or(f64::NAN);
        // the bed's top against the lowest point of the top plate's hemispheres
        let highest = run.final_state.positions.iter().map(|p| p.z).fold(f64::NEG_INFINITY, f64::max) + 0.5 * sigma;
        let tips = 0.5 * run.final_state.lengths[2] - 0.5 * sigma;
        r.row(
            &format!("fig. {fig}: gravity, top plate at γ = 13 s⁻¹, {label}"),
            if fig == "10" {
                "the solid settles within t* ≈ 3; 3–4 layers flow over it; in 0.1 < Z* < 0.2: N0 ≈ 2550 bonds, Q6 = 0.065; bottom PDF exponential"
            } else {
                "settles within t* ≈ 2; melting and compaction below 2–3 disordered layers; bottom PDF roughly exponential"
            },
            format!(
                "90 % of the fall in potential energy by t* = {}; the bed's top {} mm below the top hemispheres' tips at the end, top-plate P* {} over the second half; {} mm ({:.1} σ) of the gap with V*x > 0.05; at the end in 0.1 < Z* < 0.2: {} bonds, Q6 {}; bottom PDF {}; {:.0} % of free times shorter than the Hertz contact (t_c = {} s)",
                settling_t_star(run).map_or("–".into(), |t| fixed(t, 2)),
                fixed(1e3 * (tips - highest), 1),
                fixed(run.number(&["stress", "top", "mean"]).unwrap_or(f64::NAN), 2),
                fixed(1e3 * flowing as f64 * layer, 1),
                flowing as f64 * layer / sigma,
                bonds,
                fixed(q6.unwrap_or(f64::NAN), 3),
                run.text(&["stress", "bottom", "best_fit"]).unwrap_or("–"),
                100.0 * free,
                run.spec.material.tc.map_or("none".into(), |t| format!("{t:e}"))
            ),
            "see findings",
        );
        let [series, pdf] = stress_panels(run, false, "(c)");
        r.figure(
            &format!("fig{fig}.png"),
            format!("Fig. {fig}: gravity, bottom plate fixed, top plate at γ = 13 s⁻¹, {label}, from the ordered start: (a) Y*–Z* projection at the end, (b) V*x over the second half, (c) bottom-plate P* and its PDF"),
            2,
            &[
                projection_panel(&run.final_state, &format!("(a) projection at t* = {:.0}", run.q6.last().map_or(0.0, |q| q.t_star))),
                profile_panel("(b) streamwise velocity", "Vx*", vx, &[("second half", mean)]),
                series,
                pdf,
            ],
        )?;
    }
    Ok(())
}

fn load(r: &mut Report) -> Result<(), StudyError> {
    let Some(run) = r.run("fig12-load-400N") else { return Ok(()) };
    let free = run.number(&["free_times", "shorter_than_contact"]).unwrap_or(f64::NAN);
    let mean_free = run.number(&["free_times", "mean"]).unwrap_or(f64::NAN);
    r.row(
        "fig. 12: constant load W = 400 N on the top plate, bottom P*",
        "behaves as at fixed volume",
        format!(
            "{}: t* = {} reached in {} s; imposed P* {}; mean free time {} s, {:.1} % of free times shorter than the Hertz contact duration",
            run.text(&["status"]).unwrap_or("–"),
            fixed(run.number(&["t_star"]).unwrap_or(f64::NAN), 3),
            fixed(run.number(&["wall_seconds"]).unwrap_or(f64::NAN), 0),
            fixed(run.number(&["load", "imposed_p_star"]).unwrap_or(f64::NAN), 0),
            fixed(mean_free, 9),
            100.0 * free
        ),
        if free > 0.5 { "hard spheres do not apply" } else { "see findings" },
    );
    // the figure's run fails before its first stress bin: draw the run with plate
    // updates ten times as often, and the load the model carries beside it
    let mut panels = Vec::new();
    for (name, title) in [("probe-load-400N-fine", "(a) 400 N"), ("probe-load-0.1N", "(b) 0.1 N")] {
        if let Some(run) = r.run(name) {
            panels.extend(stress_panels(run, false, title));
        }
    }
    r.figure(
        "fig12.png",
        "Fig. 12: top plate under a constant load on a spring, bottom plate fixed, smooth e0 0.84, γ = 4 s⁻¹, from the ordered start: bottom-plate P* and its PDF (a) under the paper's 400 N, with plate updates every Δt* = 0.0002 (at the default 0.002 the run fails before its first stress bin), to t* = 1, (b) under 0.1 N, to t* = 5".into(),
        2,
        &panels,
    )
}

fn free_times(r: &mut Report) -> Result<(), StudyError> {
    let Some(run) = r.run("fig6-gamma4-e0.93") else { return Ok(()) };
    let shorter = run.number(&["free_times", "shorter_than_contact"]).unwrap_or(f64::NAN);
    let mean = run.number(&["free_times", "mean"]).unwrap_or(f64::NAN);
    r.row(
        "fig. 1: free times against the contact duration (smooth e0 0.93, γ = 4 s⁻¹)",
        "less than 3 % shorter than the contact duration; the mean free time about 100 × the contact duration",
        format!(
            "{:.1} % shorter than the Hertz duration of the impact that ends them; mean free time {} ms",
            100.0 * shorter,
            fixed(1e3 * mean, 3)
        ),
        if shorter < 0.03 { "agrees" } else { "differs" },
    );
    r.figure(
        "fig1.png",
        format!(
            "Fig. 1: PDF of free times τ over their mean τm = {} ms, smooth e0 0.93, γ = 4 s⁻¹, second half",
            fixed(1e3 * mean, 3)
        ),
        1,
        &[Panel::log_plot(
            "PDF of free times",
            "τ/τm",
            "probability density",
            vec![Series::new("", PALETTE[1], Mark::Dots, run.free_times.clone())],
        )],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_case_parses_and_starts_from_the_ordering_run() {
        for quick in [false, true] {
            let cases = cases(quick).unwrap();
            assert_eq!(cases.len(), SPECS.len());
            assert_eq!(cases[0].starts_from(), None);
            let figures = cases.iter().filter(|c| c.name.starts_with("fig"));
            assert!(
                figures.clone().count() == 13 && figures.clone().all(|c| c.starts_from().as_deref() == Some("order"))
            );
        }
    }

    #[test]
    fn the_sawtooth_steps_its_period() {
        let (t, x, dt) = sawtooth();
        let (_, ridge) = scalogram(&t, &x, dt, "s", "");
        let early = ridge[200..800].iter().sum::<f64>() / 600.0;
        let late = ridge[1200..1800].iter().sum::<f64>() / 600.0;
        // the ridge scale follows the period: a ∝ 1/f
        assert!((early - wavelet::ridge_scale(50.0)).abs() / early < 0.1, "{early}");
        assert!((late / early - 1.4).abs() < 0.1, "{late} / {early}");
    }
}
