//! PNG figures of a finished Couette job, drawn with plotters into an RGB buffer and
//! encoded with `png`: the stress series, its PDF with the fits, Q6 and the profiles.
//! The font (DejaVu Sans, licence beside it) is embedded: no fontconfig, no system
//! fonts.

use std::sync::Once;

use plotters::prelude::*;

use crate::job::Outcome;

const SIZE: (u32, u32) = (960, 540);
pub(crate) const TOP: RGBColor = RGBColor(214, 40, 40);
pub(crate) const BOTTOM: RGBColor = RGBColor(29, 53, 87);
pub(crate) const FONT: &str = "sans-serif";

/// Drawing failed (no font, or a backend error), with plotters' message.
#[derive(Debug, thiserror::Error)]
#[error("figure {figure}: {message}")]
pub struct FigureError {
    pub figure: String,
    pub message: String,
}

pub(crate) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // the bytes are a valid TrueType font, so registration cannot fail at run time
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, include_bytes!("fonts/DejaVuSans.ttf"));
    });
}

/// (file name, PNG bytes) of every figure the outcome has data for.
pub fn couette_figures(outcome: &Outcome) -> Result<Vec<(&'static str, Vec<u8>)>, FigureError> {
    let mut figures = Vec::new();
    if !outcome.stress.is_empty() {
        figures.push(("fig_stress.png", draw("fig_stress.png", |area| stress(area, outcome))?));
    }
    if outcome.stress_analysis.is_some() {
        figures.push(("fig_stress_pdf.png", draw("fig_stress_pdf.png", |area| pdf(area, outcome))?));
    }
    if outcome.q6.iter().any(|r| r.q6.is_some()) {
        figures.push(("fig_q6.png", draw("fig_q6.png", |area| q6(area, outcome))?));
    }
    if !outcome.profile_mean.is_empty() {
        figures.push(("fig_profiles.png", draw("fig_profiles.png", |area| profiles(area, outcome))?));
    }
    Ok(figures)
}

pub(crate) type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;
pub(crate) type Drawn = Result<(), Box<dyn std::error::Error>>;

fn draw(figure: &'static str, plot: impl FnOnce(&Area) -> Drawn) -> Result<Vec<u8>, FigureError> {
    draw_sized(figure, SIZE, plot)
}

/// Runs `plot` on a white canvas of `size` pixels and encodes the result as PNG.
pub(crate) fn draw_sized(
    figure: &str,
    size: (u32, u32),
    plot: impl FnOnce(&Area) -> Drawn,
) -> Result<Vec<u8>, FigureError> {
    register_font();
    let fail = |message: String| FigureError { figure: figure.to_string(), message };
    let mut pixels = vec![255u8; 3 * (size.0 * size.1) as usize];
    {
        let area = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        area.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
        plot(&area).map_err(|e| fail(e.to_string()))?;
        area.present().map_err(|e| fail(e.to_string()))?;
    }
    encode_rgb(size.0, size.1, &pixels).map_err(|e| fail(e.to_string()))
}

/// A chart's frame: its caption and room for the tick labels.
pub(crate) fn frame<'a, 'b>(
    area: &'a Area<'b>,
    caption: impl AsRef<str>,
    size: u32,
) -> ChartBuilder<'a, 'b, BitMapBackend<'b>> {
    let mut builder = ChartBuilder::on(area);
    builder.caption(caption, (FONT, size)).margin(12).x_label_area_size(40).y_label_area_size(70);
    builder
}

/// The range of some values, widened a little (and made non-empty).
pub(crate) fn span(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if lo > hi {
        return 0.0..1.0;
    }
    let pad = if hi > lo { 0.04 * (hi - lo) } else { 0.5 * lo.abs().max(1.0) };
    lo - pad..hi + pad
}

fn stress(area: &Area, o: &Outcome) -> Drawn {
    let rows = &o.stress;
    let x = span(rows.iter().map(|r| r.t_star));
    let y = span(rows.iter().flat_map(|r| [r.p_star_top, r.p_star_bottom]));
    let mut chart = frame(area, "Wall normal stress", 24).build_cartesian_2d(x, y)?;
    chart.configure_mesh().x_desc("t*").y_desc("P*").label_style((FONT, 15)).draw()?;
    chart
        .draw_series(LineSeries::new(rows.iter().map(|r| (r.t_star, r.p_star_top)), TOP))?
        .label("top plate")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], TOP));
    chart
        .draw_series(LineSeries::new(rows.iter().map(|r| (r.t_star, r.p_star_bottom)), BOTTOM))?
        .label("bottom plate")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BOTTOM));
    legend(&mut chart)
}

pub(crate) fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> Drawn
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 15))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// The histogram density of P* of both plates (points, log scale) with the fitted
/// Gaussian and exponential densities of each.
fn pdf(area: &Area, o: &Outcome) -> Drawn {
    let Some(a) = &o.stress_analysis else { return Ok(()) };
    let points = || a.pdf.iter().flatten().filter(|(_, d)| *d > 0.0);
    let x = span(a.pdf.iter().flatten().map(|(p, _)| *p));
    let d_max = points().map(|(_, d)| *d).fold(0.0, f64::max).max(1e-300);
    let d_min = points().map(|(_, d)| *d).fold(d_max, f64::min);
    let mut chart = frame(area, "PDF of P* with maximum-likelihood fits", 24)
        .build_cartesian_2d(x.clone(), (0.5 * d_min..2.0 * d_max).log_scale())?;
    chart.configure_mesh().x_desc("P*").y_desc("density").label_style((FONT, 15)).draw()?;
    let grid: Vec<f64> = (0..=400).map(|k| x.start + (x.end - x.start) * k as f64 / 400.0).collect();
    for (plate, (stats, colour)) in ["top", "bottom"].iter().zip([(&a.top, TOP), (&a.bottom, BOTTOM)]) {
        let index = usize::from(*plate == "bottom");
        chart
            .draw_series(
                a.pdf[index].iter().filter(|(_, d)| *d > 0.0).map(|&(p, d)| Circle::new((p, d), 3, colour.filled())),
            )?
            .label(format!("{plate} plate"))
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, colour.filled()));
        let visible = |d: f64| d > 0.5 * d_min;
        if let Some(g) = stats.gaussian.filter(|g| g.std > 0.0) {
            let density =
                |p: f64| (-0.5 * ((p - g.mean) / g.std).powi(2)).exp() / (g.std * (2.0 * std::f64::consts::PI).sqrt());
            let line = grid.iter().map(|&p| (p, density(p))).filter(|&(_, d)| visible(d));
            chart
                .draw_series(LineSeries::new(line, colour.stroke_width(2)))?
                .label(format!("{plate}: Gaussian"))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2)));
        }
        if let Some(e) = stats.exponential.filter(|e| e.scale > 0.0) {
            let density = |p: f64| if p >= e.shift { (-(p - e.shift) / e.scale).exp() / e.scale } else { 0.0 };
            let line = grid.iter().map(|&p| (p, density(p))).filter(|&(_, d)| visible(d));
            let dashed = colour.mix(0.5).stroke_width(2);
            chart
                .draw_series(LineSeries::new(line, dashed))?
                .label(format!("{plate}: exponential"))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], dashed));
        }
    }
    legend(&mut chart)
}

fn q6(area: &Area, o: &Outcome) -> Drawn {
    let rows: Vec<(f64, f64)> = o.q6.iter().filter_map(|r| Some((r.t_star, r.q6?))).collect();
    let x = span(rows.iter().map(|r| r.0));
    let y = span(rows.iter().map(|r| r.1).chain([0.0]));
    let mut chart = frame(area, "Bond-order parameter Q6", 24).build_cartesian_2d(x, y)?;
    chart.configure_mesh().x_desc("t*").y_desc("Q6").label_style((FONT, 15)).draw()?;
    chart.draw_series(LineSeries::new(rows.iter().copied(), BOTTOM))?;
    chart.draw_series(rows.iter().map(|&p| Circle::new(p, 3, BOTTOM.filled())))?;
    Ok(())
}

/// Solid fraction, Vx* and Q6 against Z*, side by side; a layer without centres
/// has no velocity and no bonds, and is left out of those panels.
fn profiles(area: &Area, o: &Outcome) -> Drawn {
    let rows = &o.profile_mean;
    let panels = area.split_evenly((1, 3));
    type Column = fn(&crate::job::ProfileRow) -> Option<f64>;
    let series: [(&str, Column); 3] =
        [("solid fraction", |r| Some(r.solid_fraction)), ("Vx*", |r| r.vx_star), ("Q6", |r| r.q6)];
    for (panel, (name, value)) in panels.iter().zip(series) {
        let points: Vec<(f64, f64)> = rows.iter().filter_map(|r| Some((value(r)?, r.z_star))).collect();
        let y = span(rows.iter().map(|r| r.z_star));
        let x = span(points.iter().map(|p| p.0));
        let mut chart = frame(panel, format!("{name} (window mean)"), 20).build_cartesian_2d(x, y)?;
        chart.configure_mesh().x_desc(name).y_desc("Z*").x_labels(5).label_style((FONT, 15)).draw()?;
        chart.draw_series(LineSeries::new(points.iter().copied(), TOP.stroke_width(2)))?;
        chart.draw_series(points.iter().map(|&p| Circle::new(p, 2, TOP.filled())))?;
    }
    Ok(())
}

/// `n` samples cut into at most `columns` consecutive, non-empty blocks.
pub(crate) fn pooling_blocks(n: usize, columns: usize) -> Vec<std::ops::Range<usize>> {
    let columns = n.min(columns);
    (0..columns).map(|c| c * n / columns..(c + 1) * n / columns).collect()
}

pub(crate) fn pooled_max(row: &[f64], block: std::ops::Range<usize>) -> f64 {
    row.get(block).unwrap_or_default().iter().cloned().fold(0.0, f64::max)
}

/// The wavelet modulus as a picture: time to the right, scale upward (small scales
/// at the bottom), colour from dark blue (0) through green to yellow and red (the
/// largest modulus). At most 1200 columns (max-pooled) and 4 pixels per scale.
pub fn scalogram_png(modulus: &[Vec<f64>]) -> Result<Vec<u8>, png::EncodingError> {
    let scales = modulus.len().max(1);
    let blocks = pooling_blocks(modulus.first().map_or(0, |r| r.len()).max(1), 1200);
    let columns = blocks.len();
    let rows_per_scale = 4;
    let height = scales * rows_per_scale;
    let peak = modulus.iter().flatten().cloned().fold(0.0, f64::max).max(f64::MIN_POSITIVE);
    let mut pixels = vec![0u8; 3 * columns * height];
    for (si, row) in modulus.iter().enumerate() {
        for (c, block) in blocks.iter().enumerate() {
            let rgb = colour(pooled_max(row, block.clone()) / peak);
            for k in 0..rows_per_scale {
                let y = height - 1 - (si * rows_per_scale + k);
                pixels[3 * (y * columns + c)..3 * (y * columns + c) + 3].copy_from_slice(&rgb);
            }
        }
    }
    encode_rgb(columns as u32, height as u32, &pixels)
}

/// 8-bit RGB pixels, row by row from the top, as PNG.
pub(crate) fn encode_rgb(width: u32, height: u32, pixels: &[u8]) -> Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    // figures are mostly flat colour: the best deflate with adaptive filters makes
    // them several times smaller than the default
    encoder.set_compression(png::Compression::Best);
    encoder.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
    encoder.write_header()?.write_image_data(pixels)?;
    Ok(out)
}

/// Piecewise-linear colour map over [0, 1]: dark blue, blue, green, yellow, red.
pub(crate) fn colour(x: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 5] =
        [[0.05, 0.03, 0.25], [0.1, 0.35, 0.75], [0.15, 0.7, 0.45], [0.95, 0.85, 0.15], [0.8, 0.1, 0.1]];
    let t = x.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let k = (t.floor() as usize).min(STOPS.len() - 2);
    let f = t - k as f64;
    let mix = |i: usize| ((STOPS[k][i] * (1.0 - f) + STOPS[k + 1][i] * f) * 255.0).round() as u8;
    [mix(0), mix(1), mix(2)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::job::{self, Control};
    use crate::observe::wavelet;
    use crate::spec::{Capacity, JobSpec};

    /// A short Couette run gives all four figures, each a PNG of the set size with
    /// both plates' colours and dark text on white.
    #[test]
    fn a_couette_run_draws_every_figure() {
        let spec = JobSpec::from_json(
            r#"{"scene": {"kind": "couette", "particles": 300, "solid_fraction": 0.4, "gap": 0.024,
                          "wall_spheres_per_side": 8, "shear_rate": 10.0, "temperature": 1e-3},
                "run": {"until": {"t_star": 4.0}},
                "observe": {"q6": {"every_t_star": 0.5}, "profiles": {"every_t_star": 0.5}}}"#,
        )
        .unwrap();
        let outcome = job::run(&spec, Capacity::default(), None, &mut |_| Control::Continue).unwrap();
        let figures = couette_figures(&outcome).unwrap();
        let names: Vec<&str> = figures.iter().map(|(n, _)| *n).collect();
        assert_eq!(names, ["fig_stress.png", "fig_stress_pdf.png", "fig_q6.png", "fig_profiles.png"]);
        for (name, bytes) in &figures {
            let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().unwrap();
            let mut pixels = vec![0; reader.output_buffer_size()];
            let info = reader.next_frame(&mut pixels).unwrap();
            assert_eq!((info.width, info.height), SIZE, "{name}");
            let count = |c: RGBColor| pixels.chunks(3).filter(|p| p == &[c.0, c.1, c.2]).count();
            let colours: &[RGBColor] = match *name {
                "fig_q6.png" => &[BOTTOM],
                "fig_profiles.png" => &[TOP],
                _ => &[TOP, BOTTOM],
            };
            for &c in colours {
                assert!(count(c) > 100, "{name}: nothing drawn in {c:?}");
            }
            // the caption, alone in the top band: glyph pixels from the embedded font
            let band = &pixels[..3 * SIZE.0 as usize * 36];
            let text = band.chunks(3).filter(|p| p.iter().all(|&c| c < 100)).count();
            assert!(text > 300, "{name}: no caption drawn ({text} dark pixels)");
        }
    }

    /// Pooling blocks cover every sample once, in order, none empty.
    #[test]
    fn pooling_blocks_partition_the_samples() {
        for (n, columns) in [(0, 10), (1, 10), (7, 10), (10, 10), (2001, 2000), (150_000, 2000), (150_001, 1200)] {
            let blocks = pooling_blocks(n, columns);
            assert_eq!(blocks.len(), n.min(columns));
            assert!(blocks.iter().all(|b| !b.is_empty()));
            assert!(blocks.windows(2).all(|w| w[0].end == w[1].start));
            assert_eq!((blocks.first().map_or(0, |b| b.start), blocks.last().map_or(0, |b| b.end)), (0, n));
        }
        assert_eq!(pooled_max(&[0.5, 3.0, 1.0, 2.0], 2..4), 2.0);
    }

    /// The scalogram of a sine decodes to the expected size, its reddest row at the
    /// ridge scale.
    #[test]
    fn scalogram_shows_the_ridge_of_a_sine() {
        let (dt, f0) = (0.01, 2.0);
        let signal: Vec<f64> = (0..2000).map(|k| (2.0 * std::f64::consts::PI * f0 * k as f64 * dt).sin()).collect();
        let scales = wavelet::log_scales(0.05, 2.0, 40);
        let png_bytes = scalogram_png(&wavelet::modulus(&signal, dt, &scales)).unwrap();
        let decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (1200, 160));
        // the column in the middle: find the row whose red channel is largest
        let column = 600;
        let red_row = (0..info.height as usize).max_by_key(|&y| {
            let p = 3 * (y * info.width as usize + column);
            (buf[p] as i32) - (buf[p + 1] as i32)
        });
        let scale_index = (info.height as usize - 1 - red_row.unwrap()) / 4;
        let expect = scales.iter().position(|&a| a >= wavelet::ridge_scale(f0)).unwrap();
        assert!((scale_index as i64 - expect as i64).abs() <= 1, "{scale_index} vs {expect}");
    }
}
