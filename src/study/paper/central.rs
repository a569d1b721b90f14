//! The paper's central test (figs. 4–5): from each replica's crystal, smooth and
//! rough spheres sheared at 4 s⁻¹; does the crystal melt, and what do the plates
//! beside the crystal and beside the quasi-fluid feel?

use super::cases::{AREA_PREFIX, CENTRAL_REPLICAS, MATERIALS, WIDE_TRANSDUCER};
use super::claims::{Claim, Measure, Ours};
use super::panels::{pdf_panel, profile_panel};
use super::report::Report;
use super::start::crystal_of;
use super::statements;
use crate::observe::wall_stress::{plate_stress, StressRow};
use crate::study::analysis::{
    by_layers, fixed, melts, peak_over_mean, q6_plateau, rebinned, run_half_t_star, solid_plateau, Side,
};
use crate::study::figures::{Mark, Panel, Series, PALETTE};
use crate::study::readback::Run;
use crate::study::StudyError;

/// The runs of one material, each with the plate its start's crystal rests on
/// (true: the top; a crystal through the gap, in its middle or none: the top, as
/// the paper's).
pub(super) fn material_runs<'a>(r: &Report<'a>, material: &str) -> Vec<(&'a Run, bool)> {
    (1..=CENTRAL_REPLICAS)
        .filter_map(|k| Some((r.run(&format!("central-{material}-r{k}"))?, crystal_on_top(r, k))))
        .collect()
}

/// A run with whether its start's crystal rests on the top plate.
type RunBeside<'a> = (&'a Run, bool);

fn crystal_on_top(r: &Report, replica: u64) -> bool {
    r.run(&format!("order-r{replica}")).and_then(crystal_of).map_or(true, |c| c.side != Side::Bottom)
}

/// P* of one plate over the averaging window: the whole plate or its transducer.
pub(super) fn window(rows: &[StressRow], from_t: f64, top: bool) -> Vec<f64> {
    rows.iter().filter(|r| r.t >= from_t).map(|r| if top { r.p_star_top } else { r.p_star_bottom }).collect()
}

fn family(signal: &[f64]) -> String {
    plate_stress(signal).best_fit.map_or("none".into(), |f| f.name().into())
}

/// One value per run, as a measure over the runs.
fn over<'a>(runs: &[(&'a Run, bool)], f: impl Fn(&'a Run, bool) -> Option<f64>) -> Ours {
    let values: Vec<f64> = runs.iter().filter_map(|&(run, top)| f(run, top)).collect();
    Measure::over(&values).map_or(Ours::Missing("no run finished".into()), Ours::Number)
}

fn outcomes<'a>(runs: &[(&'a Run, bool)], f: impl Fn(&'a Run, bool) -> Option<String>) -> Ours {
    let o: Vec<String> = runs.iter().filter_map(|&(run, top)| f(run, top)).collect();
    if o.is_empty() {
        Ours::Missing("no run finished".into())
    } else {
        Ours::Outcomes(o)
    }
}

/// Bin widths of the PDF table, as multiples of the runs' bins (Δt* = 0.01).
const REBIN: [usize; 3] = [1, 5, 50];

pub(super) fn section(r: &mut Report) -> Result<(), StudyError> {
    let mut gathered = Gathered::default();
    for (k, (material, e0, mu)) in MATERIALS.iter().enumerate() {
        let runs = material_runs(r, material);
        if runs.is_empty() {
            continue;
        }
        let rough = *mu > 0.0;
        let label = if rough { format!("{material} (e0 {e0}, μ {mu})") } else { format!("smooth e0 {e0}") };
        let m = Material { k, name: material, mu: *mu, label };
        // Q6 and the solid-like share against t*: the mean over the replicas
        gathered.q6_curves.push(Series::new(m.label.clone(), PALETTE[k], Mark::Line, mean_series(&runs, |q| q.q6)));
        let solid = mean_series(&runs, |q| q.solid_like);
        gathered.solid_curves.push(Series::new(m.label.clone(), PALETTE[k], Mark::Line, solid));
        claims(r, &m, &runs);
        gathered.order_rows.push(order_row(&m, &runs));
        pdf_rows(r, &mut gathered, &m, &runs);
        panels(&mut gathered.panels, &m, &runs);
    }
    if gathered.q6_curves.is_empty() {
        return Ok(());
    }
    tables(r, &mut gathered);
    figure(r, gathered)
}

/// One material of the central test.
struct Material<'a> {
    /// its colour's index
    k: usize,
    name: &'a str,
    mu: f64,
    label: String,
}

impl Material<'_> {
    fn rough(&self) -> bool {
        self.mu > 0.0
    }
}

/// What the materials' runs give the tables and the figure.
#[derive(Default)]
struct Gathered {
    q6_curves: Vec<Series>,
    solid_curves: Vec<Series>,
    pdf_rows: Vec<Vec<String>>,
    order_rows: Vec<Vec<String>>,
    panels: Vec<Panel>,
    /// (material, whether the wide transducer's run has the same whole-plate P* as r1)
    same_bits: Vec<(String, bool)>,
}

/// A plate's P* over the second half: the plate beside the crystal
/// (`crystal_side`) or the one beside the quasi-fluid.
fn beside(run: &Run, crystal_side: bool, top: bool) -> Vec<f64> {
    window(&run.stress, run.window_start(), top == crystal_side)
}

/// The paper's statements of a material, beside its replicas.
fn claims(r: &mut Report, m: &Material, runs: &[RunBeside]) {
    let (rough, label) = (m.rough(), &m.label);
    let measured = format!("{} replicas, Q6 in each start's crystal slab, second half of t* = 150", runs.len());
    let fate = Claim::new(
        if rough { "fig. 4a" } else { "fig. 5c–d" },
        &format!("{label} from the ordered start, γ = 4 s⁻¹: the crystal"),
        if rough { statements::ROUGH_MELTS } else { statements::SMOOTH_KEEPS },
        outcomes(runs, |run, _| melts(run).map(str::to_string)),
        format!("{measured}; melts: its solid-like share over the second half below half its start"),
    );
    r.claim(fate);
    if rough {
        let paper = if m.mu > 0.2 { statements::GLASS_PLATEAU } else { statements::STEEL_PLATEAU };
        r.claim(Claim::new(
            "fig. 4a",
            &format!("Q6 plateau of {label}"),
            paper,
            over(runs, |run, _| q6_plateau(run).map(|p| p.0)),
            measured.clone(),
        ));
    }
    let whole = format!("{} replicas, whole plate, Δt* = 0.05, second half", runs.len());
    r.claim(Claim::new(
        if rough { "fig. 4b–c" } else { "fig. 5a–b" },
        &format!("{label}: PDF of P* on the plate beside the crystal"),
        if rough { statements::GAUSSIAN } else { statements::EXPONENTIAL },
        outcomes(runs, |run, top| Some(family(&rebinned(&beside(run, true, top), 5)))),
        whole.clone(),
    ));
    if !rough {
        r.claim(Claim::new(
            "fig. 5e–f",
            &format!("{label}: PDF of P* on the plate beside the quasi-fluid"),
            statements::GAUSSIAN,
            outcomes(runs, |run, top| Some(family(&rebinned(&beside(run, false, top), 5)))),
            whole.clone(),
        ));
        let transducer = |run: &Run, top: bool| window(&run.transducer, run.window_start(), top);
        r.claim(Claim::new(
            "fig. 5a",
            &format!("{label}: largest P* over its mean on the plate beside the crystal"),
            statements::PEAK_CRYSTAL,
            over(runs, |run, top| peak_over_mean(&transducer(run, top)).map(|p| p.0)),
            format!(
                "{} replicas, the 1 cm transducer, Δt* = 0.01, largest over mean in each fifth of the second half",
                runs.len()
            ),
        ));
    }
}

/// Q6 and the solid-like share at the start and over the second half, and each
/// replica's verdict.
fn order_row(m: &Material, runs: &[RunBeside]) -> Vec<String> {
    let start = |f: fn(&crate::job::Q6Row) -> Option<f64>| {
        let v: Vec<f64> = runs.iter().filter_map(|(run, _)| run.q6.first().and_then(f)).collect();
        Measure::over(&v).map_or("–".into(), |m| m.text())
    };
    let plateau = |f: fn(&Run) -> Option<(f64, f64)>| {
        let v: Vec<f64> = runs.iter().filter_map(|(run, _)| f(run).map(|p| p.0)).collect();
        Measure::over(&v).map_or("–".into(), |m| m.text())
    };
    vec![
        m.label.clone(),
        start(|q| q.q6),
        plateau(q6_plateau),
        start(|q| q.solid_like),
        plateau(solid_plateau),
        runs.iter().map(|(run, _)| melts(run).unwrap_or("–")).collect::<Vec<_>>().join(", "),
    ]
}

/// The PDF table's rows of a material: areas × bin widths, both plates; the wide
/// transducer is the first replica's run again.
fn pdf_rows(r: &Report, gathered: &mut Gathered, m: &Material, runs: &[RunBeside]) {
    let (material, label) = (m.name, &m.label);
    let wide: Vec<(&Run, bool)> =
        r.run(&format!("{AREA_PREFIX}{material}")).map(|run| (run, crystal_on_top(r, 1))).into_iter().collect();
    if let (Some((run, _)), Some(first)) = (wide.first(), r.run(&format!("central-{material}-r1"))) {
        gathered.same_bits.push((material.to_string(), run.stress == first.stress));
    }
    let wide_label = format!("{:.0} cm transducer (r1 only)", 100.0 * WIDE_TRANSDUCER);
    let areas: [(&str, &[RunBeside], bool); 3] =
        [("whole plate", runs, false), (&wide_label, &wide, true), ("1 cm transducer", runs, true)];
    for (area, area_runs, on_transducer) in areas {
        for k in REBIN {
            for crystal_side in [true, false] {
                let signals: Vec<Vec<f64>> = area_runs
                    .iter()
                    .map(|&(run, top)| {
                        let series = if on_transducer { &run.transducer } else { &run.stress };
                        rebinned(&window(series, run.window_start(), top == crystal_side), k)
                    })
                    .filter(|s| s.len() >= 10)
                    .collect();
                if signals.is_empty() {
                    continue;
                }
                let bin = runs[0].0.spec.observe.stress_bin_t_star * k as f64;
                let families: Vec<String> = signals.iter().map(|s| family(s)).collect();
                let peaks: Vec<f64> = signals.iter().map(|s| plate_stress(s).max_over_mean).collect();
                let ks = |gauss: bool| {
                    let v: Vec<f64> = signals
                        .iter()
                        .filter_map(|s| {
                            let p = plate_stress(s);
                            if gauss {
                                p.gaussian.map(|g| g.ks)
                            } else {
                                p.exponential.map(|e| e.ks)
                            }
                        })
                        .collect();
                    Measure::over(&v).map_or("–".into(), |m| m.text())
                };
                gathered.pdf_rows.push(vec![
                    label.clone(),
                    area.to_string(),
                    if crystal_side { "crystal".into() } else { "quasi-fluid".into() },
                    fixed(bin, 3),
                    families.join(", "),
                    Measure::over(&peaks).map_or("–".into(), |m| m.text()),
                    ks(true),
                    ks(false),
                ]);
            }
        }
    }
}

/// The first replica's signal beside the crystal, and its PDFs.
fn panels(panels: &mut Vec<Panel>, m: &Material, runs: &[RunBeside]) {
    let (k, label) = (m.k, &m.label);
    let (first, top) = runs[0];
    let from = run_half_t_star(first);
    let series: Vec<(f64, f64)> =
        first.stress.iter().map(|s| (s.t_star, if top { s.p_star_top } else { s.p_star_bottom })).collect();
    panels.push(Panel::plot(
        format!("{label}: P* beside the crystal (r1)"),
        "t*",
        "P*",
        vec![Series::new("", PALETTE[k], Mark::Line, series)],
    ));
    panels.push(pdf_panel(
        &rebinned(&beside(first, true, top), 5),
        &format!("{label}: PDF beside the crystal, t* > {from:.0}, Δt* = 0.05"),
    ));
    panels.push(pdf_panel(&rebinned(&beside(first, false, top), 5), &format!("{label}: PDF beside the quasi-fluid")));
}

fn tables(r: &mut Report, gathered: &mut Gathered) {
    r.table(
        "The central test: does the crystal melt?",
        "Each material from the crystals of the replicas (γ = 4 s⁻¹, t* = 150): Q6 and the solid-like share in the slab of each start's crystal, at the start and over the second half (mean ± standard error over the replicas), and each replica's verdict (melts: the share over the second half below half its start).",
        &["material", "Q6 at the start", "Q6, second half", "solid-like at the start", "solid-like, second half", "per replica"],
        std::mem::take(&mut gathered.order_rows),
    );
    r.table(
        "The central test: PDFs of P* by area, bin and plate",
        "Each material from the crystals of the replicas (γ = 4 s⁻¹, t* = 150, the second half): the best fit of the PDF of P* on the plate beside the crystal and on the plate beside the quasi-fluid, over the whole plate (400 hemispheres) and over transducers of 3 cm (the first replica only) and 1 cm at its centre (the hemispheres whose centres lie on it), in bins of Δt* = 0.01, 0.05 and 0.5 (the runs' bins, and means of 5 and 50 of them); the largest P* over the mean, and the Kolmogorov–Smirnov distances of both fits, over the replicas. The paper does not say over what area or time it sampled its stress; Miller et al. measured on a small transducer.",
        &["material", "area", "plate beside", "bin Δt*", "best fit per replica", "max/mean", "KS Gaussian", "KS exponential"],
        std::mem::take(&mut gathered.pdf_rows),
    );
    let same_bits = &gathered.same_bits;
    if !same_bits.is_empty() {
        let same: Vec<&str> = same_bits.iter().filter(|(_, same)| *same).map(|(m, _)| m.as_str()).collect();
        let differ: Vec<&str> = same_bits.iter().filter(|(_, same)| !*same).map(|(m, _)| m.as_str()).collect();
        r.text(
            "The wider transducer's runs",
            format!(
                "The runs `{AREA_PREFIX}*` are the first replica's central runs again with a transducer of {:.0} cm: an observer does not change the dynamics, so their whole-plate P* is the same bits as the first replica's. Same bits: {}; differ: {}.",
                100.0 * WIDE_TRANSDUCER,
                if same.is_empty() { "none".into() } else { same.join(", ") },
                if differ.is_empty() { "none".into() } else { differ.join(", ") },
            ),
        );
    }
}

/// Figs. 4–5: Q6 and the solid-like share of every material, its signal and PDFs,
/// and the layers' profiles.
fn figure(r: &mut Report, gathered: Gathered) -> Result<(), StudyError> {
    let mut all = vec![
        Panel::plot("(a) Q6 in the start's crystal slab, mean of the replicas", "t*", "Q6", gathered.q6_curves),
        Panel::plot(
            "(a') solid-like share in that slab, mean of the replicas",
            "t*",
            "solid-like share",
            gathered.solid_curves,
        ),
    ];
    all.extend(gathered.panels);
    let mut profiles = Vec::new();
    for (material, _, _) in MATERIALS {
        if let Some((run, _)) = material_runs(r, material).first() {
            let sigma_star = run.spec.scene.diameter / run.summary.scene.lx;
            profiles.push((material, by_layers(&run.profile_mean(run_half_t_star(run)), sigma_star)));
        }
    }
    let named: Vec<(&str, Vec<crate::job::ProfileRow>)> = profiles.iter().map(|(m, p)| (*m, p.clone())).collect();
    all.push(profile_panel("(d) V*x by layer, second half (r1)", "V*x", |r| r.vx_star, &named));
    all.push(profile_panel(
        "(e) solid fraction by layer, second half (r1)",
        "solid fraction",
        |r| Some(r.solid_fraction),
        &named,
    ));
    r.figure(
        "fig4.png",
        "Figs. 4–5: from each replica's crystal at γ = 4 s⁻¹: (a) Q6 and (a') the solid-like share in the slab of the start's crystal against t*, the mean over the replicas; then for each material the first replica's P* on the plate beside the crystal, its PDF (Δt* = 0.05) and the PDF on the plate beside the quasi-fluid, with both fits; (d) V*x and (e) solid fraction by layer over the second half".into(),
        3,
        &all,
    )
}

/// The mean over runs of a Q6-row value at each t* the runs share.
fn mean_series(runs: &[(&Run, bool)], value: fn(&crate::job::Q6Row) -> Option<f64>) -> Vec<(f64, f64)> {
    let Some((first, _)) = runs.first() else { return Vec::new() };
    first
        .q6
        .iter()
        .enumerate()
        .filter_map(|(i, row)| {
            let values: Vec<f64> = runs.iter().filter_map(|(run, _)| run.q6.get(i).and_then(value)).collect();
            (values.len() == runs.len()).then(|| (row.t_star, values.iter().sum::<f64>() / values.len() as f64))
        })
        .collect()
}
