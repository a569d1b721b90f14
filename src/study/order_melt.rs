//! The order/melt map, `granflow study order-melt` (beyond the paper, whose section
//! 3.1 leaves where the ordered phase melts "beyond the scope"): the paper's cell
//! from its ordered state, swept over shear rate × friction × e0 with seeds, each
//! point classified from the solid-like share of its start's crystal as ordered,
//! melted or intermittent, beside its Q6 and its wall-stress PDF; `docs/studies/order-melt.md` with the map as a figure and a
//! table, and what the sweep cost.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::{json, Value};

use super::document::table;
use super::figures::{figure, Mark, Panel, Series, PALETTE};
use super::{Case, Ended, Plan, StudyError};
use crate::job::Summary;
use crate::results::{self, write_atomic};
use crate::spec::JobSpec;
use crate::sweep::{Axis, Point, SweepSpec};

/// The paper's ordered state, made by `granflow study paper` and committed.
const ORDERED_START: &str = "docs/paper/runs/order-r1/final_state.xyz";

/// The seeded relative change of the ordered state's velocities that makes each
/// seed its own replica (a restart is otherwise the stored state exactly).
const PERTURB: f64 = 1e-9;

/// Length of each run in t*.
const T_STAR: f64 = 30.0;

/// A point is ordered while the solid-like share of its start's crystal stays above
/// this share of what it was at the start.
const HOLD: f64 = 0.5;

/// Of the samples of the second half: at least this share above the line is
/// ordered, at most `1 − ORDERED_SHARE` melted, between the two intermittent.
const ORDERED_SHARE: f64 = 0.9;

/// The sweep: the paper's cell (4296 spheres, Lx = 80.7 mm, walls of hemispheres)
/// from the first ordering run's crystal, with V0 fixed at the paper's 0.082 m/s.
fn sweep(quick: bool) -> SweepSpec {
    let t_star = if quick { 0.5 } else { T_STAR };
    let base = json!({
        "scene": {"kind": "couette", "particles": 4296, "diameter": 0.004, "density": 2500.0,
                  "solid_fraction": 0.5395, "gap": 0.041, "wall_spheres_per_side": 20, "wall_jitter": 0.25,
                  "shear_rate": 4.0, "initial": {"kind": "restart", "path": ORDERED_START, "perturb": PERTURB}},
        "material": {"restitution": {"model": "velocity_dependent", "e0": 0.93, "v0": 0.082}, "friction": 0.0},
        "run": {"until": {"t_star": t_star}, "seed": 1},
        "observe": {"q6": {"every_t_star": if quick { 0.1 } else { 0.5 }, "z_star": [0.01, 0.2]},
                    "profiles": {"every_t_star": if quick { 0.5 } else { 5.0 }}}
    });
    let axes = if quick {
        json!({"scene.shear_rate": [1.0, 13.0], "material.friction": [0.0, 0.41]})
    } else {
        json!({
            "scene.shear_rate": {"log": [0.25, 13.0], "points": 6},
            "material.friction": [0.0, 0.123, 0.41],
            "material.restitution.e0": [0.84, 0.93],
            "run.seed": {"count": 2}
        })
    };
    let Value::Object(axes) = axes else { unreachable!("a literal object") };
    SweepSpec { base, axes }
}

fn points(quick: bool) -> Result<(Vec<Axis>, Vec<Point>), StudyError> {
    sweep(quick).points().map_err(|errors| StudyError::Case {
        case: "order-melt".into(),
        message: errors.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "),
    })
}

fn name(point: &Point) -> String {
    format!("point-{:04}", point.index)
}

/// The order/melt map with its report in `out`: its runs go to `out/order-melt-runs`, its report to
/// `out/order-melt.md`.
pub fn plan(out: &Path, quick: bool) -> Result<Plan, StudyError> {
    Ok(Plan {
        name: "order-melt",
        cases: cases(quick)?,
        runs: out.join("order-melt-runs"),
        report,
        written: out.join("order-melt.md"),
    })
}

pub fn cases(quick: bool) -> Result<Vec<Case>, StudyError> {
    let (_, points) = points(quick)?;
    points
        .iter()
        .map(|p| {
            let spec = JobSpec::from_json(&p.spec.to_string())
                .map_err(|e| StudyError::Case { case: name(p), message: e.to_string() })?;
            Ok(Case { name: name(p), spec, adapt: Some(super::analysis::measure_in_start_crystal) })
        })
        .collect()
}

/// What a point's solid-like share says.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Ordered,
    Melted,
    Intermittent,
}

impl Phase {
    fn as_str(self) -> &'static str {
        match self {
            Phase::Ordered => "ordered",
            Phase::Melted => "melted",
            Phase::Intermittent => "intermittent",
        }
    }
}

/// The share of the second half's samples (t*, solid-like share) at or above
/// `HOLD` × the start's, and the phase it gives; None without samples.
pub fn classify(solid: &[(f64, f64)]) -> Option<(f64, Phase)> {
    let (&(_, start), &(end, _)) = (solid.first()?, solid.last()?);
    let line = HOLD * start;
    let late: Vec<f64> = solid.iter().filter(|(t, _)| *t >= 0.5 * end).map(|(_, q)| *q).collect();
    if late.is_empty() {
        return None;
    }
    let share = late.iter().filter(|q| **q >= line).count() as f64 / late.len() as f64;
    let phase = if share >= ORDERED_SHARE {
        Phase::Ordered
    } else if share <= 1.0 - ORDERED_SHARE {
        Phase::Melted
    } else {
        Phase::Intermittent
    };
    Some((share, phase))
}

/// The fields of a point the map is drawn over, as its spec has them.
const FIELDS: [&str; 4] = ["scene.shear_rate", "material.friction", "material.restitution.e0", "run.seed"];

/// One point as the report shows it.
struct Row {
    /// the point's `FIELDS`
    values: Vec<f64>,
    q6_start: f64,
    q6_late: f64,
    solid_start: f64,
    solid_late: f64,
    share: f64,
    phase: Phase,
    fit: String,
    p_mean: f64,
    wall_seconds: f64,
    collisions: f64,
}

/// (t*, value) samples of a run's series.
type Samples = Vec<(f64, f64)>;

/// A run's summary, its Q6 series (t*, Q6) and its solid-like share (t*, share),
/// from the files a clone keeps.
fn read_point(dir: &Path) -> Result<(Summary, Samples, Samples), StudyError> {
    let summary =
        results::read_summary(dir).map_err(|message| StudyError::Files { path: dir.join("summary.json"), message })?;
    let rows = super::readback::read_q6(dir)?;
    let q6 = rows.iter().filter_map(|r| Some((r.t_star, r.q6?))).collect();
    let solid = rows.iter().filter_map(|r| Some((r.t_star, r.solid_like?))).collect();
    Ok((summary, q6, solid))
}

fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len().max(1) as f64
}

pub fn report(runs: &Path, out: &Path, ended: &Ended, quick: bool) -> Result<(), StudyError> {
    let (axes, points) = points(quick)?;
    let (rows, missing) = read_rows(runs, &axes, &points, ended)?;
    let map = Map::of(&rows);
    let png = figure("order-melt map", 1, &[map.panel(&rows)])?;
    let figure_path = out.join("order-melt");
    std::fs::create_dir_all(&figure_path).map_err(super::io(&figure_path))?;
    write_atomic(&figure_path, "map.png", &png).map_err(super::io(&figure_path))?;
    let mut md = String::new();
    let _ = writeln!(md, "# The order/melt map (beyond the paper)\n");
    intro(&mut md, out, quick);
    outcomes(&mut md, &rows);
    replicas(&mut md, &rows);
    let _ = writeln!(md, "![the map](order-melt/map.png)\n");
    let _ = writeln!(md, "## The map\n");
    map.table(&mut md, &rows);
    let _ = writeln!(md, "\n## Every point\n");
    points_table(&mut md, &rows);
    if !missing.is_empty() {
        let _ = writeln!(md, "\n## Points without a result\n");
        for m in &missing {
            let _ = writeln!(md, "- {m}");
        }
    }
    cost(&mut md, &rows, quick);
    write_atomic(out, "order-melt.md", md.as_bytes()).map_err(super::io(out))
}

/// The indices of `FIELDS` in a row's values.
const GAMMA: usize = 0;
const MU: usize = 1;
const E0: usize = 2;
const SEED: usize = 3;

/// Each point's row, and what could not be read of the others.
fn read_rows(
    runs: &Path,
    axes: &[Axis],
    points: &[Point],
    ended: &Ended,
) -> Result<(Vec<Row>, Vec<String>), StudyError> {
    let mut rows = Vec::new();
    let mut missing = Vec::new();
    for (point, result) in points.iter().zip(ended) {
        if let Err(e) = result {
            missing.push(format!("{}: {e}", point.label(axes)));
            continue;
        }
        let (summary, q6, solid) = read_point(&runs.join(name(point)))?;
        let Some((share, phase)) = classify(&solid) else {
            missing.push(format!("{}: no solid-like samples", point.label(axes)));
            continue;
        };
        let late_of = |series: &[(f64, f64)]| {
            let end = series.last().map_or(0.0, |q| q.0);
            mean(&series.iter().filter(|(t, _)| *t >= 0.5 * end).map(|(_, q)| *q).collect::<Vec<_>>())
        };
        let top = summary.stress.as_ref().map(|s| &s.top);
        rows.push(Row {
            values: FIELDS
                .iter()
                .map(|f| crate::sweep::get_path(&point.spec, f).and_then(Value::as_f64).unwrap_or(f64::NAN))
                .collect(),
            q6_start: q6.first().map_or(f64::NAN, |q| q.1),
            q6_late: late_of(&q6),
            solid_start: solid[0].1,
            solid_late: late_of(&solid),
            share,
            phase,
            fit: top.and_then(|t| t.best_fit).map_or("–", |f| f.name()).to_string(),
            p_mean: top.map_or(f64::NAN, |t| t.mean),
            wall_seconds: summary.wall_seconds,
            collisions: summary.collisions as f64,
        });
    }
    Ok((rows, missing))
}

/// The map's layout: one line per (friction, e0), the shear rates along it, one
/// mark per seed.
struct Map {
    lines: Vec<(f64, f64)>,
    seeds: Vec<f64>,
}

impl Map {
    fn of(rows: &[Row]) -> Map {
        let mut lines: Vec<(f64, f64)> = Vec::new();
        for row in rows {
            let key = (row.values[MU], row.values[E0]);
            if !lines.iter().any(|l| l.0.to_bits() == key.0.to_bits() && l.1.to_bits() == key.1.to_bits()) {
                lines.push(key);
            }
        }
        let mut seeds: Vec<f64> = rows.iter().map(|r| r.values[SEED]).filter(|s| s.is_finite()).collect();
        seeds.sort_by(f64::total_cmp);
        seeds.dedup();
        Map { lines, seeds }
    }

    fn line_of(&self, row: &Row) -> usize {
        let key = (row.values[MU], row.values[E0]);
        self.lines
            .iter()
            .position(|l| l.0.to_bits() == key.0.to_bits() && l.1.to_bits() == key.1.to_bits())
            .unwrap_or(0)
    }

    /// Where a seed's mark sits beside its line.
    fn offset(&self, row: &Row) -> f64 {
        let k = self.seeds.iter().position(|s| s.to_bits() == row.values[SEED].to_bits()).unwrap_or(0) as f64;
        if self.seeds.len() > 1 {
            0.3 * (k / (self.seeds.len() - 1) as f64 - 0.5)
        } else {
            0.0
        }
    }

    fn panel(&self, rows: &[Row]) -> Panel {
        let series: Vec<Series> = [Phase::Ordered, Phase::Intermittent, Phase::Melted]
            .iter()
            .zip([PALETTE[1], PALETTE[4], PALETTE[0]])
            .map(|(phase, colour)| {
                let at = rows
                    .iter()
                    .filter(|r| r.phase == *phase)
                    .map(|r| (r.values[GAMMA].log10(), self.line_of(r) as f64 + 1.0 + self.offset(r)))
                    .collect();
                Series::new(phase.as_str(), colour, Mark::Dots, at)
            })
            .collect();
        let caption = "order/melt map: line k = (mu, e0) of the table, seeds side by side";
        Panel::plot(caption, "log10 shear rate (1/s)", "line k", series)
    }

    /// The phases of each line at each shear rate.
    fn table(&self, md: &mut String, rows: &[Row]) {
        let mut rates: Vec<f64> = rows.iter().map(|r| r.values[GAMMA]).collect();
        rates.sort_by(f64::total_cmp);
        rates.dedup_by(|a, b| a.to_bits() == b.to_bits());
        let mut header = vec!["line".to_string(), "μ".into(), "e0".into()];
        header.extend(rates.iter().map(|g| format!("γ = {g:.3} s⁻¹")));
        let cells = self.lines.iter().enumerate().map(|(k, (m, e))| {
            let mut cells = vec![(k + 1).to_string(), m.to_string(), e.to_string()];
            cells.extend(rates.iter().map(|g| {
                let here: Vec<&str> = rows
                    .iter()
                    .filter(|r| self.line_of(r) == k && r.values[GAMMA].to_bits() == g.to_bits())
                    .map(|r| r.phase.as_str())
                    .collect();
                if here.is_empty() {
                    "–".into()
                } else {
                    here.join(", ")
                }
            }));
            cells
        });
        table(md, &header, cells);
    }
}

/// What was run, and the rule of the phases.
fn intro(md: &mut String, out: &Path, quick: bool) {
    let _ = writeln!(
        *md,
        "Made by `granflow study order-melt --out {}`{}. The paper's cell (4296 spheres, Lx = 80.7 mm, \
         walls of hemispheres) from the crystal of its first ordering run (`{ORDERED_START}`), velocity-dependent e \
         with V0 = 0.082 m/s and velocities changed by a seeded relative {PERTURB:e}, run for t* = {} at each point of shear rate × friction μ × e0 \
         × seed. A point is **ordered** when at least {:.0} % of the samples of its second \
         half (every {} t*) keep the solid-like share of the start's crystal slab (ten Wolde–Frenkel, \
         `observe.q6`'s rule) at or above {HOLD} × its share at the start, **melted** when at most {:.0} % do, \
         **intermittent** between. Q6 in that slab, and the wall stress PDF's better fit (top plate, \
         second half: Gaussian or exponential, by likelihood), are shown beside it.\n",
        out.display(),
        if quick {
            " --quick (two rates and frictions for t* = 0.5: it checks the pipeline, not the physics)"
        } else {
            ""
        },
        if quick { 0.5 } else { T_STAR },
        100.0 * ORDERED_SHARE,
        if quick { 0.1 } else { 0.5 },
        100.0 * (1.0 - ORDERED_SHARE),
    );
}

/// How many points ended in each phase, and the ranges of their order.
fn outcomes(md: &mut String, rows: &[Row]) {
    let count = |phase: Phase| rows.iter().filter(|r| r.phase == phase).count();
    let range = |f: fn(&Row) -> f64| {
        rows.iter().map(f).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| (a.min(q), b.max(q)))
    };
    let ((q_lo, q_hi), (s_lo, s_hi)) = (range(|r| r.q6_late), range(|r| r.solid_late));
    let fits = |fit: &str| rows.iter().filter(|r| r.fit == fit).count();
    let _ = writeln!(
        *md,
        "Of {} points, {} are ordered, {} intermittent and {} melted. Over the second halves the \
         mean solid-like share of the start's crystal slab lies between {s_lo:.3} and {s_hi:.3}, \
         and its Q6 between {q_lo:.3} and {q_hi:.3} (uncorrelated bonds give the reference of about \
         0.01 in `q6.csv`). The top plate's stress PDF is fitted better by a Gaussian at {} points \
         and by an exponential at {}.\n",
        rows.len(),
        count(Phase::Ordered),
        count(Phase::Intermittent),
        count(Phase::Melted),
        fits("gaussian"),
        fits("exponential"),
    );
}

/// Whether the seeds made independent replicas.
fn replicas(md: &mut String, rows: &[Row]) {
    // a restart takes its whole state from the file: do the seeds differ at all?
    let same_but_seed =
        |a: &Row, b: &Row| a.values[..3].iter().zip(&b.values[..3]).all(|(x, y)| x.to_bits() == y.to_bits());
    let replicas: Vec<(&Row, &Row)> = rows
        .iter()
        .enumerate()
        .flat_map(|(k, a)| rows[k + 1..].iter().filter(move |b| same_but_seed(a, b)).map(move |b| (a, b)))
        .collect();
    let identical = replicas
        .iter()
        .filter(|(a, b)| a.collisions == b.collisions && a.p_mean.to_bits() == b.p_mean.to_bits())
        .count();
    if !replicas.is_empty() && identical == 0 {
        let _ = writeln!(
            *md,
            "Each seed is a replica of its own: the ordered state's velocities are changed by a \
             seeded relative {PERTURB:e} (`scene.initial.perturb`), and none of the {} pairs of \
             points that differ only in `run.seed` ran identically.\n",
            replicas.len()
        );
    } else if !replicas.is_empty() {
        let _ = writeln!(
            *md,
            "**The seeds are no replicas here.** Of {} pairs of points that differ only in \
             `run.seed`, {identical} ran identically (the same collisions and the same mean P*top \
             to the bit): a restart takes positions and velocities from the file, and the seed \
             draws only a random start. The map therefore holds one trajectory per (γ, μ, e0); \
             independent replicas from the ordered start would need a restart whose velocities \
             are drawn again, which the spec does not offer yet.\n",
            replicas.len()
        );
    }
}

fn points_table(md: &mut String, rows: &[Row]) {
    let header = [
        "μ",
        "e0",
        "γ s⁻¹",
        "seed",
        "Q6 start",
        "Q6 second half",
        "solid-like start",
        "solid-like second half",
        "samples held",
        "phase",
        "P*top mean",
        "PDF fit",
        "wall s",
    ];
    let cells = rows.iter().map(|r| {
        vec![
            r.values[MU].to_string(),
            r.values[E0].to_string(),
            format!("{:.3}", r.values[GAMMA]),
            r.values[SEED].to_string(),
            format!("{:.3}", r.q6_start),
            format!("{:.3}", r.q6_late),
            format!("{:.3}", r.solid_start),
            format!("{:.3}", r.solid_late),
            format!("{:.2}", r.share),
            r.phase.as_str().to_string(),
            format!("{:.3}", r.p_mean),
            r.fit.clone(),
            format!("{:.0}", r.wall_seconds),
        ]
    });
    table(md, &header, cells);
}

/// What the sweep cost, and what it would cost at the paper's length.
fn cost(md: &mut String, rows: &[Row], quick: bool) {
    let cpu: f64 = rows.iter().map(|r| r.wall_seconds).sum();
    let t_star = if quick { 0.5 } else { T_STAR };
    let collisions: f64 = rows.iter().map(|r| r.collisions).sum();
    let _ = writeln!(md, "\n## Cost\n");
    let _ = writeln!(
        *md,
        "{} points, {:.3e} collisions, {:.0} s of one core ({:.2} core-hours; {:.0} s per point on \
         average, {:.2e} collisions/s). On machines of two cores like this one, the sweep takes \
         {:.1} machine-hours: {} machine(s) finish it within an hour (one worker per core, \
         `granflow worker --store postgres://… --exit-when-empty` as the Indexed Job of \
         `deploy/k8s/shared/sweep-workers.yaml`). At the paper's t* = 150 a point costs about \
         150 / t* times as much: {:.1} machine-hours, {} machines for an hour.",
        rows.len(),
        collisions,
        cpu,
        cpu / 3600.0,
        cpu / rows.len().max(1) as f64,
        collisions / cpu.max(1e-9),
        cpu / 7200.0,
        (cpu / 7200.0).ceil().max(1.0),
        cpu / 7200.0 * 150.0 / t_star,
        (cpu / 7200.0 * 150.0 / t_star).ceil().max(1.0)
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The phase follows the share of the second half's samples above half the
    /// start: all above is ordered, all below melted, a mix intermittent.
    #[test]
    fn the_phase_is_read_from_the_second_half() {
        let series = |late: &[f64]| -> Vec<(f64, f64)> {
            let mut s = vec![(0.0, 0.6), (1.0, 0.1)];
            s.extend(late.iter().enumerate().map(|(k, q)| (2.0 + k as f64, *q)));
            s
        };
        let ordered = classify(&series(&[0.5; 20])).unwrap();
        assert_eq!(ordered, (1.0, Phase::Ordered), "a dip in the first half does not count");
        assert_eq!(classify(&series(&[0.05; 20])).unwrap().1, Phase::Melted);
        let mixed: Vec<f64> = (0..20).map(|k| if k % 2 == 0 { 0.5 } else { 0.1 }).collect();
        let (share, phase) = classify(&series(&mixed)).unwrap();
        assert_eq!(phase, Phase::Intermittent);
        assert!((share - 0.5).abs() < 0.06, "{share}");
        assert!(classify(&[]).is_none());
    }

    /// The sweep has the issue's axes: 6 rates from 0.25 to 13, 3 frictions, 2 e0,
    /// 2 seeds; every point builds.
    #[test]
    fn the_map_sweeps_the_issue_axes() {
        let (axes, points) = points(false).unwrap();
        assert_eq!(points.len(), 72);
        let rates = &axes.iter().find(|a| a.path == "scene.shear_rate").unwrap().values;
        assert_eq!(
            (rates.len(), rates[0].as_f64(), rates[5].as_f64().map(|g| (g - 13.0).abs() < 1e-12)),
            (6, Some(0.25), Some(true))
        );
        assert_eq!(cases(true).unwrap().len(), 4);
    }
}
