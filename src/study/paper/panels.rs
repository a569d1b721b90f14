//! The panels the paper study's figures are made of: a plate's stress series and
//! its PDF, a projection of the particles, layer profiles, a scalogram.

use crate::observe::{distribution, wavelet};
use crate::scene::Snapshot;
use crate::study::analysis::{run_half_t_star, window_signal};
use crate::study::figures::{tick, Mark, Panel, Series, PALETTE};
use crate::study::readback::Run;

/// The stress series of one plate, and its histogram with the two fits.
/// A plate's P* against t* and its PDF, captioned `titles` (each panel its own).
pub(super) fn stress_panels(run: &Run, top: bool, titles: [&str; 2]) -> [Panel; 2] {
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
pub(super) fn pdf_panel(sample: &[f64], caption: &str) -> Panel {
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
pub(super) fn projection_panel(state: &Snapshot, caption: &str) -> Panel {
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
pub(super) fn profile_panel(
    caption: &str,
    name: &str,
    value: Column,
    curves: &[(&str, Vec<crate::job::ProfileRow>)],
) -> Panel {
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
pub(super) fn scalogram(times: &[f64], signal: &[f64], dt: f64, caption: &str) -> (Panel, Vec<f64>) {
    let mean = signal.iter().sum::<f64>() / signal.len().max(1) as f64;
    let centred: Vec<f64> = signal.iter().map(|x| x - mean).collect();
    let span = signal.len() as f64 * dt;
    let scales = wavelet::log_scales(2.0 * dt, (0.25 * span).max(4.0 * dt), 48);
    let modulus = wavelet::modulus(&centred, dt, &scales);
    let ridge = wavelet::ridge(&modulus, &scales);
    (Panel::Scalogram { caption: caption.into(), unit: "t*".into(), times: times.to_vec(), scales, modulus }, ridge)
}
