//! The paper study's report as Markdown: the paper's statements beside ours, the
//! cell, the findings, the tables, the figures and the runs.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use super::cases::{cases, QUICK_PARTICLES};
use super::claims::Claim;
use crate::study::analysis::fixed;
use crate::study::document::table;
use crate::study::figures::{figure, Panel};
use crate::study::readback::Run;
use crate::study::{Ended, StudyError};

/// What the report says, gathered section by section.
pub(super) struct Report<'a> {
    runs: &'a BTreeMap<String, Run>,
    pub(super) claims: Vec<Claim>,
    /// (title, Markdown) of the sections of prose the numbers make
    texts: Vec<(String, String)>,
    tables: Vec<Table>,
    /// (file, caption, PNG)
    pub(super) figures: Vec<(String, String, Vec<u8>)>,
}

struct Table {
    title: String,
    question: String,
    header: Vec<&'static str>,
    rows: Vec<Vec<String>>,
}

impl<'a> Report<'a> {
    pub(super) fn new(runs: &'a BTreeMap<String, Run>) -> Self {
        Report { runs, claims: Vec::new(), texts: Vec::new(), tables: Vec::new(), figures: Vec::new() }
    }

    pub(super) fn run(&self, name: &str) -> Option<&'a Run> {
        self.runs.get(name)
    }

    pub(super) fn claim(&mut self, claim: Claim) {
        self.claims.push(claim);
    }

    pub(super) fn text(&mut self, title: &str, body: String) {
        self.texts.push((title.into(), body));
    }

    pub(super) fn table(&mut self, title: &str, question: &str, header: &[&'static str], rows: Vec<Vec<String>>) {
        if !rows.is_empty() {
            self.tables.push(Table { title: title.into(), question: question.into(), header: header.to_vec(), rows });
        }
    }

    pub(super) fn figure(
        &mut self,
        file: &str,
        caption: String,
        columns: usize,
        panels: &[Panel],
    ) -> Result<(), StudyError> {
        if panels.is_empty() {
            return Ok(());
        }
        let png = figure(file, columns, panels)?;
        self.figures.push((file.to_string(), caption, png));
        Ok(())
    }
}

pub(super) fn markdown(r: &Report, ended: &Ended, quick: bool, out: &Path) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# Jalali et al. (2002) in the paper's cell, from the paper's own start\n");
    if quick {
        let _ = writeln!(md, "**Quick run** (`--quick`): {QUICK_PARTICLES} particles, a few units of t*; a check of the pipeline, not of the physics.\n");
    }
    let (cpu, runs) = ended.iter().flatten().fold((0.0, 0), |(s, n), f| (s + f.wall_seconds, n + 1));
    let _ = writeln!(
        md,
        "Regenerate with `cargo run --release -- study paper --out {}` (on this 2-core machine the {runs} runs took {:.0} CPU-minutes, run two at a time; finished runs are kept and not rerun, and `--only PREFIX` runs some of them). Each figure's case restarts from the crystal of an ordering run, as the paper's section 3.1 does. The base specs are in `examples/paper/`; each run's spec, summary, Q6 series and mean profile are in `runs/` with the series this report reads, gzipped (`*.csv.gz`, `final_state.xyz.gz`: a clone regenerates the report from them with `--report-only`), and the table below as data in `statements.json`.\n",
        out.display(),
        cpu / 60.0
    );
    let _ = writeln!(md, "Contents: [the paper's statements beside ours](#the-papers-statements-beside-ours), [the cell](#the-cell), [findings](#findings-where-ours-differs-from-the-paper-and-why), [tables](#tables), [figures](#figures), [runs](#runs).\n");
    let _ = writeln!(md, "## The paper's statements beside ours\n");
    let _ = writeln!(md, "Each verdict is computed from the rule beside it (the paper's values and the rules in `src/study/paper/statements.rs`, the verdicts in `claims.rs`); \"s.e.\" is the standard error over the replicas, or of five block means over the second half of a single run.\n");
    let _ =
        writeln!(md, "| where | statement | paper | ours (measured on) | rule | verdict |\n|---|---|---|---|---|---|");
    for c in &r.claims {
        let _ = writeln!(md, "{}", c.row());
    }
    let _ = writeln!(md);
    for (title, body) in &r.texts {
        let _ = writeln!(md, "## {title}\n\n{body}\n");
    }
    // the findings are written by hand from the numbers of this report, beside it
    if let Ok(findings) = std::fs::read_to_string(out.join("findings.md")) {
        let _ = writeln!(md, "{findings}");
    }
    let _ = writeln!(md, "## Tables\n");
    for t in &r.tables {
        let _ = writeln!(md, "### {}\n\n{}\n", t.title, t.question);
        table(&mut md, &t.header, t.rows.iter().cloned());
        let _ = writeln!(md);
    }
    let _ = writeln!(md, "## Figures\n");
    for (file, caption, _) in &r.figures {
        let _ = writeln!(md, "{caption}\n\n![{file}](figures/{file})\n");
    }
    runs_table(&mut md, r, ended, quick);
    md
}

fn runs_table(md: &mut String, r: &Report, ended: &Ended, quick: bool) {
    let _ = writeln!(md, "## Runs\n");
    let _ = writeln!(md, "| case | spec | seed | status | t* | collisions | wall s | wall s per unit t* |\n|---|---|---|---|---|---|---|---|");
    let names: Vec<String> = cases(quick).map(|c| c.into_iter().map(|c| c.name).collect()).unwrap_or_default();
    for (name, result) in names.iter().zip(ended) {
        let run = r.run(name);
        let summary = run.map(|x| &x.summary);
        let status = match result {
            Ok(f) => format!("{}{}", f.status.name(), f.error.as_ref().map_or(String::new(), |e| format!(" ({e})"))),
            Err(e) => format!("not run: {e}"),
        };
        let t_star = summary.and_then(|s| s.t_star).unwrap_or(f64::NAN);
        let wall_seconds = summary.map_or(f64::NAN, |s| s.wall_seconds);
        let _ = writeln!(
            md,
            "| {name} | [spec](runs/{name}/spec.json) | {} | {status} | {} | {:.3e} | {} | {} |",
            run.map_or(0, |x| x.spec.run.seed),
            fixed(t_star, 2),
            summary.map_or(f64::NAN, |s| s.collisions as f64),
            fixed(wall_seconds, 0),
            fixed(wall_seconds / t_star, 2)
        );
    }
}
