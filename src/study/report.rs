//! The study's report as Markdown: the paper's statements beside ours, the probes'
//! tables, the runs and the figures.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use super::analysis::fixed;
use super::figures::{figure, Panel};
use super::paper::{QUICK_PARTICLES, SPECS};
use super::readback::Run;
use super::{Ended, StudyError};

/// One line of the table: the paper's statement and value, ours, and what follows.
struct Statement {
    what: String,
    paper: String,
    ours: String,
    verdict: String,
}

/// What the report says, gathered section by section.
pub(super) struct Report<'a> {
    runs: &'a BTreeMap<String, Run>,
    rows: Vec<Statement>,
    /// the probes' tables
    pub(super) tables: Vec<ProbeTable>,
    /// (file, caption, PNG)
    pub(super) figures: Vec<(String, String, Vec<u8>)>,
}

pub(super) struct ProbeTable {
    pub title: String,
    pub question: String,
    pub header: Vec<&'static str>,
    pub rows: Vec<Vec<String>>,
}

impl<'a> Report<'a> {
    pub(super) fn new(runs: &'a BTreeMap<String, Run>) -> Self {
        Report { runs, rows: Vec::new(), tables: Vec::new(), figures: Vec::new() }
    }

    pub(super) fn run(&self, name: &str) -> Option<&'a Run> {
        self.runs.get(name)
    }

    pub(super) fn row(&mut self, what: &str, paper: &str, ours: String, verdict: &str) {
        self.rows.push(Statement { what: what.into(), paper: paper.into(), ours, verdict: verdict.into() });
    }

    pub(super) fn figure(
        &mut self,
        file: &str,
        caption: String,
        columns: usize,
        panels: &[Panel],
    ) -> Result<(), StudyError> {
        let png = figure(file, columns, panels)?;
        self.figures.push((file.to_string(), caption, png));
        Ok(())
    }
}

pub(super) fn markdown(r: &Report, ended: &Ended, quick: bool, out: &Path) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# Jalali et al. (2002) from the paper's own start\n");
    if quick {
        let _ = writeln!(md, "**Quick run** (`--quick`): {QUICK_PARTICLES} particles, a few units of t*; a check of the pipeline, not of the physics.\n");
    }
    let (cpu, runs) = ended.iter().flatten().fold((0.0, 0), |(s, n), f| (s + f.wall_seconds, n + 1));
    let _ = writeln!(
        md,
        "Regenerate with `cargo run --release -- study paper --out {}` (on this 2-core machine the {runs} runs took {:.0} CPU-minutes, run two at a time; finished runs are kept and not rerun). Every figure's case restarts from the final state of the ordering run (`examples/paper/order.json`), as the paper's section 3.1 does; each probe's spec says where it starts. Specs in `examples/paper/`, each run's spec and summary in `runs/`.\n",
        out.display(),
        cpu / 60.0
    );
    let _ = writeln!(md, "Contents: [the paper's statements beside ours](#the-papers-statements-beside-ours), [findings](#findings-where-ours-differs-from-the-paper-and-why), [the probes](#why-ours-differs-the-probes), [figures](#figures), [runs](#runs).\n");
    statements(&mut md, r);
    // the findings are written by hand from the numbers below, beside the report
    if let Ok(findings) = std::fs::read_to_string(out.join("findings.md")) {
        let _ = writeln!(md, "{findings}");
    }
    probes(&mut md, r);
    let _ = writeln!(md, "## Figures\n");
    for (file, caption, _) in &r.figures {
        let _ = writeln!(md, "{caption}\n\n![{file}](figures/{file})\n");
    }
    runs_table(&mut md, r, ended);
    md
}

fn statements(md: &mut String, r: &Report) {
    let _ = writeln!(md, "## The paper's statements beside ours\n");
    let _ = writeln!(md, "| statement | paper | ours | |\n|---|---|---|---|");
    for s in &r.rows {
        let _ = writeln!(md, "| {} | {} | {} | {} |", s.what, s.paper, s.ours, s.verdict);
    }
    let _ = writeln!(md, "\nError bars: standard error of five block means over the second half of the run.\n");
}

fn probes(md: &mut String, r: &Report) {
    if !r.tables.is_empty() {
        let _ = writeln!(md, "## Why ours differs: the probes\n");
    }
    for t in &r.tables {
        let _ = writeln!(md, "### {}\n\n{}\n", t.title, t.question);
        let _ = writeln!(md, "| {} |\n|{}", t.header.join(" | "), "---|".repeat(t.header.len()));
        for row in &t.rows {
            let _ = writeln!(md, "| {} |", row.join(" | "));
        }
        let _ = writeln!(md);
    }
}

fn runs_table(md: &mut String, r: &Report, ended: &Ended) {
    let _ = writeln!(md, "## Runs\n");
    let _ = writeln!(md, "| case | spec | seed | status | t* | collisions | wall s | wall s per unit t* |\n|---|---|---|---|---|---|---|---|");
    for ((name, _), result) in SPECS.iter().zip(ended) {
        let run = r.run(name);
        let number = |k: &str| run.and_then(|x| x.number(&[k])).unwrap_or(f64::NAN);
        let status = match result {
            Ok(f) => format!("{:?}{}", f.status, f.error.as_ref().map_or(String::new(), |e| format!(" ({e})")))
                .to_lowercase(),
            Err(e) => format!("not run: {e}"),
        };
        let t_star = number("t_star");
        let _ = writeln!(
            md,
            "| {name} | [spec](../../examples/paper/{name}.json) | {} | {status} | {} | {:.3e} | {} | {} |",
            run.map_or(0, |x| x.spec.run.seed),
            fixed(t_star, 2),
            number("collisions"),
            fixed(number("wall_seconds"), 0),
            fixed(number("wall_seconds") / t_star, 2)
        );
    }
}
