//! Figures of a study report: panels of curves, point clouds and wavelet scalograms
//! laid out on a grid, drawn with the plotting plumbing of `results::figures`.

use plotters::coord::ranged1d::ValueFormatter;
use plotters::prelude::*;

use super::StudyError;
use crate::results::figures::{draw_sized, frame, legend, span, Area, Drawn, FONT};

/// Pixels of one panel.
const PANEL: (u32, u32) = (600, 400);

/// Colours told apart in print and by most colour-blind readers (Okabe–Ito).
pub const PALETTE: [RGBColor; 7] = [
    RGBColor(213, 94, 0),
    RGBColor(0, 114, 178),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
];

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mark {
    Line,
    Dashed,
    Dots,
}

/// One labelled set of points.
#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub colour: RGBColor,
    pub mark: Mark,
    pub points: Vec<(f64, f64)>,
}

impl Series {
    pub fn new(label: impl Into<String>, colour: RGBColor, mark: Mark, points: Vec<(f64, f64)>) -> Self {
        Series { label: label.into(), colour, mark, points }
    }
}

/// What one panel shows.
#[derive(Clone, Debug)]
pub enum Panel {
    Plot {
        caption: String,
        x: String,
        y: String,
        series: Vec<Series>,
        log_y: bool,
    },
    /// |C(a, b)| rows by scale over the times, with a colour bar; `unit` of both
    Scalogram {
        caption: String,
        unit: String,
        times: Vec<f64>,
        scales: Vec<f64>,
        modulus: Vec<Vec<f64>>,
    },
}

impl Panel {
    pub fn plot(caption: impl Into<String>, x: &str, y: &str, series: Vec<Series>) -> Self {
        Panel::Plot { caption: caption.into(), x: x.into(), y: y.into(), series, log_y: false }
    }

    pub fn log_plot(caption: impl Into<String>, x: &str, y: &str, series: Vec<Series>) -> Self {
        Panel::Plot { caption: caption.into(), x: x.into(), y: y.into(), series, log_y: true }
    }
}

/// Draws `panels` on a grid `columns` wide and returns the PNG.
pub fn figure(name: &str, columns: usize, panels: &[Panel]) -> Result<Vec<u8>, StudyError> {
    let columns = columns.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(columns).max(1);
    let size = (PANEL.0 * columns as u32, PANEL.1 * rows as u32);
    draw_sized(name, size, |area| {
        for (panel, cell) in panels.iter().zip(area.split_evenly((rows, columns)).iter()) {
            match panel {
                Panel::Plot { caption, x, y, series, log_y } => plot(cell, caption, x, y, series, *log_y)?,
                Panel::Scalogram { caption, unit, times, scales, modulus } => {
                    scalogram(cell, caption, unit, times, scales, modulus)?
                }
            }
        }
        Ok(())
    })
    .map_err(|e| StudyError::Figure { figure: e.figure, message: e.message })
}

/// The share of a panel's height that its legend takes, one line per labelled
/// series: the y range gets this much room above the data, so the legend (upper
/// right) covers none of it.
fn legend_room(series: &[Series]) -> f64 {
    match series.iter().filter(|s| !s.label.is_empty()).count() {
        0 | 1 => 0.0,
        n => 0.07 * n as f64 + 0.04,
    }
}

fn plot(area: &Area, caption: &str, x: &str, y: &str, series: &[Series], log_y: bool) -> Drawn {
    let all = || series.iter().flat_map(|s| s.points.iter()).filter(|p| p.0.is_finite() && p.1.is_finite());
    let x_range = span(all().map(|p| p.0));
    // the data fill the panel below the legend's share of it
    let room = legend_room(series);
    if log_y {
        let positive = || all().map(|p| p.1).filter(|y| *y > 0.0);
        let hi = positive().fold(f64::MIN_POSITIVE, f64::max);
        let lo = positive().fold(hi, f64::min);
        let (lo, hi) = (0.5 * lo, 2.0 * hi);
        let top = hi * (hi / lo).powf(room / (1.0 - room));
        let mut chart = frame(area, caption, 18).build_cartesian_2d(x_range, (lo..top).log_scale())?;
        mesh(&mut chart, x, y)?;
        for s in series {
            let points: Vec<(f64, f64)> = s.points.iter().copied().filter(|p| p.1 > 0.0).collect();
            draw_series(&mut chart, s, points)?;
        }
        return labels(&mut chart, series);
    }
    let y_range = span(all().map(|p| p.1));
    let top = y_range.end + (y_range.end - y_range.start) * room / (1.0 - room);
    let mut chart = frame(area, caption, 18).build_cartesian_2d(x_range, y_range.start..top)?;
    mesh(&mut chart, x, y)?;
    for s in series {
        draw_series(&mut chart, s, s.points.clone())?;
    }
    labels(&mut chart, series)
}

/// A tick label: at most four significant digits, exponent form when tiny or huge.
pub(super) fn tick(v: &f64) -> String {
    let a = v.abs();
    // a linear axis's tick at zero arrives as roundoff
    if a < 1e-14 {
        "0".into()
    } else if (1e-2..1e4).contains(&a) {
        let text = format!("{v:.3}");
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        // 1.012e5, 2e-6: the mantissa's needless zeros dropped
        let text = format!("{v:.3e}");
        let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, "0"));
        format!("{}e{exponent}", mantissa.trim_end_matches('0').trim_end_matches('.'))
    }
}

/// Axes with their names, a faint grid and short tick labels.
fn mesh<'a, X, Y>(chart: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<X, Y>>, x: &str, y: &str) -> Drawn
where
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    chart
        .configure_mesh()
        .x_desc(x)
        .y_desc(y)
        .light_line_style(RGBColor(238, 238, 238))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style((FONT, 13))
        .draw()?;
    Ok(())
}

fn labels<'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, CT>,
    series: &[Series],
) -> Drawn {
    // one curve needs no legend: the caption names it
    if series.iter().filter(|s| !s.label.is_empty()).count() > 1 {
        legend(chart)?;
    }
    Ok(())
}

fn draw_series<'a, X, Y>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<X, Y>>,
    s: &Series,
    points: Vec<(f64, f64)>,
) -> Drawn
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let colour = s.colour;
    // plotters joins thick segments with mitres, which shoot out at the sharp
    // turns of a noisy signal: long series are drawn one pixel wide
    let width = if points.len() > 300 { 1 } else { 2 };
    let drawn = match s.mark {
        Mark::Line => chart.draw_series(LineSeries::new(points, colour.stroke_width(width)))?,
        Mark::Dashed => chart.draw_series(DashedLineSeries::new(points, 8, 5, colour.stroke_width(2)))?,
        Mark::Dots => chart.draw_series(points.into_iter().map(|p| Circle::new(p, 2, colour.filled())))?,
    };
    if !s.label.is_empty() {
        let mark = s.mark;
        drawn.label(s.label.clone()).legend(move |(x, y)| match mark {
            Mark::Dots => Circle::new((x + 10, y), 3, colour.filled()).into_dyn(),
            _ => PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2)).into_dyn(),
        });
    }
    Ok(())
}

/// Colour of a modulus relative to the largest, as in the jobs' `wavelet.png`.
fn heat(x: f64) -> RGBColor {
    let [r, g, b] = crate::results::figures::colour(x);
    RGBColor(r, g, b)
}

/// The wavelet modulus over t* (right) and scale (up, log), max-pooled to at most
/// 300 columns, with a colour bar of |C| on the right.
fn scalogram(area: &Area, caption: &str, unit: &str, times: &[f64], scales: &[f64], modulus: &[Vec<f64>]) -> Drawn {
    let (map, bar) = area.split_horizontally(PANEL.0 - 110);
    let n = times.len();
    if n < 2 || scales.len() < 2 {
        return Ok(());
    }
    let columns = n.min(300);
    let blocks: Vec<std::ops::Range<usize>> = (0..columns).map(|c| c * n / columns..(c + 1) * n / columns).collect();
    let peak = modulus.iter().flatten().cloned().fold(0.0, f64::max).max(f64::MIN_POSITIVE);
    // cell edges: geometric midpoints between scales
    let ratio = (scales[1] / scales[0]).sqrt();
    let (lo, hi) = (scales[0] / ratio, scales[scales.len() - 1] * ratio);
    let mut chart = frame(&map, caption, 18).build_cartesian_2d(times[0]..times[n - 1], (lo..hi).log_scale())?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(unit)
        .y_desc(format!("scale a ({unit})"))
        .y_label_formatter(&tick)
        .label_style((FONT, 13))
        .draw()?;
    let cells = scales.iter().zip(modulus).flat_map(|(&a, row)| {
        blocks.iter().map(move |b| {
            let value = row.get(b.clone()).unwrap_or_default().iter().cloned().fold(0.0, f64::max);
            let t1 = times[(b.end).min(n - 1)];
            Rectangle::new([(times[b.start], a / ratio), (t1, a * ratio)], heat(value / peak).filled())
        })
    });
    chart.draw_series(cells)?;
    let mut key = ChartBuilder::on(&bar)
        .margin_top(40)
        .margin_bottom(40)
        .margin_right(8)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..1.0, 0.0..peak)?;
    key.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc("|C(a, b)|")
        .y_labels(5)
        .y_label_formatter(&tick)
        .label_style((FONT, 12))
        .draw()?;
    let steps = 100;
    key.draw_series((0..steps).map(|k| {
        let (y0, y1) = (peak * k as f64 / steps as f64, peak * (k + 1) as f64 / steps as f64);
        Rectangle::new([(0.0, y0), (1.0, y1)], heat((k as f64 + 0.5) / steps as f64).filled())
    }))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(png: &[u8]) -> (u32, u32, Vec<u8>) {
        let mut reader = png::Decoder::new(std::io::Cursor::new(png)).read_info().unwrap();
        let mut pixels = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut pixels).unwrap();
        (info.width, info.height, pixels)
    }

    /// A grid of a plot, a log plot and a scalogram: the size the grid sets, every
    /// series' colour drawn, and the scalogram's peak (red) where the signal is.
    #[test]
    fn panels_are_drawn_on_their_grid() {
        let line: Vec<(f64, f64)> = (0..100).map(|k| (k as f64, (k as f64 * 0.1).sin())).collect();
        let decay: Vec<(f64, f64)> = (0..100).map(|k| (k as f64, (-0.05 * k as f64).exp())).collect();
        let times: Vec<f64> = (0..400).map(|k| k as f64 * 0.01).collect();
        let scales = crate::observe::wavelet::log_scales(0.02, 1.0, 24);
        let signal: Vec<f64> = times.iter().map(|t| (2.0 * std::f64::consts::PI * 5.0 * t).sin()).collect();
        let modulus = crate::observe::wavelet::modulus(&signal, 0.01, &scales);
        let panels = [
            Panel::plot("sine", "x", "y", vec![Series::new("sine", PALETTE[0], Mark::Line, line)]),
            Panel::log_plot("decay", "x", "y", vec![Series::new("", PALETTE[1], Mark::Dots, decay)]),
            Panel::Scalogram { caption: "sine".into(), unit: "s".into(), times, scales, modulus },
        ];
        let (w, h, pixels) = decode(&figure("test", 2, &panels).unwrap());
        assert_eq!((w, h), (2 * PANEL.0, 2 * PANEL.1));
        let count = |c: RGBColor| pixels.chunks(3).filter(|p| p == &[c.0, c.1, c.2]).count();
        assert!(count(PALETTE[0]) > 100 && count(PALETTE[1]) > 20);
        assert!(count(heat(1.0)) > 50, "no cell of the largest modulus");
    }
}
