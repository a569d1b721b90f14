//! The paper's statements as data: what it says and its value, the rule by which
//! ours agrees or differs, and our measurement over the replicas with its error.
//! The verdict is computed from the rule, never written by hand; the table is kept
//! as `statements.json` beside the report.

use serde::Serialize;

pub(super) use super::statements::{Paper, Rule};

/// A measured number over independent runs: their mean, and the standard error of
/// that mean (over runs, or over one run's block means where there is one run).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub(super) struct Measure {
    pub mean: f64,
    pub error: f64,
    /// independent runs behind it
    pub runs: usize,
}

impl Measure {
    /// The mean and standard error of one value per run (at least two for an
    /// error; one run alone has an error of NaN).
    pub(super) fn over(values: &[f64]) -> Option<Measure> {
        let values: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let n = values.len();
        if n == 0 {
            return None;
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let error = if n > 1 {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64 / n as f64).sqrt()
        } else {
            f64::NAN
        };
        Some(Measure { mean, error, runs: n })
    }

    /// One run's value with the error of its block means.
    pub(super) fn one((mean, error): (f64, f64)) -> Measure {
        Measure { mean, error, runs: 1 }
    }

    /// `mean ± error (n runs)` with the digits the error supports.
    pub(super) fn text(&self) -> String {
        let digits = if self.error > 0.0 { (1.0 - self.error.log10().floor()).clamp(0.0, 6.0) as usize } else { 3 };
        let runs = if self.runs > 1 { format!(" ({} runs)", self.runs) } else { String::new() };
        if self.error.is_finite() {
            format!("{:.digits$} ± {:.digits$}{runs}", self.mean, self.error)
        } else {
            format!("{:.3}{runs}", self.mean)
        }
    }
}

/// What we measured for a statement.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Ours {
    Number(Measure),
    /// the outcome of each run
    Outcomes(Vec<String>),
    /// nothing to judge by (the runs did not finish, or the quantity is undefined)
    Missing(String),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub(super) enum Verdict {
    Agrees,
    Differs,
    NoResult,
}

impl Verdict {
    fn word(self) -> &'static str {
        match self {
            Verdict::Agrees => "agrees",
            Verdict::Differs => "differs",
            Verdict::NoResult => "no result",
        }
    }
}

/// One row of the table.
#[derive(Clone, Debug, Serialize)]
pub(super) struct Claim {
    /// where in the paper (fig. 4a, section 3.1)
    pub figure: String,
    pub statement: String,
    /// the paper's value or words
    pub paper: String,
    /// the rule, in words
    pub rule: String,
    /// ours in words, with its error
    pub ours: String,
    /// ours as a number, where it is one
    pub value: Option<Measure>,
    pub verdict: Verdict,
    /// what ours is measured on (the runs, the slab, the plate)
    pub measured: String,
}

/// Judges `ours` by `rule`.
pub(super) fn verdict(rule: &Rule, ours: &Ours) -> Verdict {
    let err = |m: &Measure| if m.error.is_finite() { 2.0 * m.error } else { 0.0 };
    match (rule, ours) {
        (_, Ours::Missing(_)) => Verdict::NoResult,
        (Rule::Near { value, tolerance }, Ours::Number(m)) => agree((m.mean - value).abs() <= tolerance + err(m)),
        (Rule::AtLeast(v), Ours::Number(m)) => agree(m.mean + err(m) >= *v),
        (Rule::AtMost(v), Ours::Number(m)) => agree(m.mean - err(m) <= *v),
        (Rule::Outcome(o), Ours::Outcomes(outcomes)) => match most_common(outcomes) {
            Some(top) => agree(top == *o),
            None => Verdict::NoResult,
        },
        // a number judged as an outcome, or the reverse: a wrong pairing in the
        // report's code, shown as such
        _ => Verdict::NoResult,
    }
}

fn agree(yes: bool) -> Verdict {
    if yes {
        Verdict::Agrees
    } else {
        Verdict::Differs
    }
}

/// The outcome most runs had (the first of a tie, in the order first seen).
fn most_common(outcomes: &[String]) -> Option<&str> {
    let mut counts: Vec<(&str, usize)> = Vec::new();
    for o in outcomes {
        match counts.iter_mut().find(|(name, _)| name == o) {
            Some(c) => c.1 += 1,
            None => counts.push((o, 1)),
        }
    }
    let best = counts.iter().map(|c| c.1).max()?;
    counts.iter().find(|c| c.1 == best).map(|c| c.0)
}

/// The counts of each outcome, `3 gaussian, 1 exponential`.
fn tally(outcomes: &[String]) -> String {
    let mut seen: Vec<(&str, usize)> = Vec::new();
    for o in outcomes {
        match seen.iter_mut().find(|(name, _)| name == o) {
            Some(c) => c.1 += 1,
            None => seen.push((o, 1)),
        }
    }
    seen.iter().map(|(name, n)| format!("{n} {name}")).collect::<Vec<_>>().join(", ")
}

impl Claim {
    pub(super) fn new(figure: &str, statement: &str, paper: Paper, ours: Ours, measured: String) -> Claim {
        let Paper { says, rule } = paper;
        let verdict = verdict(&rule, &ours);
        let (text, value) = match &ours {
            Ours::Number(m) => (m.text(), Some(*m)),
            Ours::Outcomes(o) => (tally(o), None),
            Ours::Missing(why) => (why.clone(), None),
        };
        Claim {
            figure: figure.into(),
            statement: statement.into(),
            paper: says.into(),
            rule: rule.words(),
            ours: text,
            value,
            verdict,
            measured,
        }
    }

    /// The row of the Markdown table.
    pub(super) fn row(&self) -> String {
        format!(
            "| {} | {} | {} | {} ({}) | {} | {} |",
            self.figure,
            self.statement,
            self.paper,
            self.ours,
            self.measured,
            self.rule,
            self.verdict.word()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn runs(v: &[f64]) -> Ours {
        Ours::Number(Measure::over(v).unwrap())
    }

    /// The mean and standard error over runs: (1, 2, 3) is 2 ± 1/√3.
    #[test]
    fn a_measure_over_runs() {
        let m = Measure::over(&[1.0, 2.0, 3.0]).unwrap();
        assert_eq!((m.mean, m.runs), (2.0, 3));
        assert!((m.error - 1.0 / 3f64.sqrt()).abs() < 1e-15);
        assert!(Measure::over(&[4.0]).unwrap().error.is_nan());
        assert_eq!(Measure::over(&[f64::NAN]), None);
        assert_eq!(Measure::over(&[0.5, 0.52]).unwrap().text(), "0.510 ± 0.010 (2 runs)");
    }

    /// Each rule can say both: within the tolerance and the error bar, or not; a
    /// bound met within two errors; the most common outcome; and no measurement is
    /// no result, never an agreement.
    #[test]
    fn verdicts_follow_their_rules() {
        let near = Rule::Near { value: 0.5712, tolerance: 0.01 };
        assert_eq!(verdict(&near, &runs(&[0.565, 0.567, 0.569])), Verdict::Agrees);
        assert_eq!(verdict(&near, &runs(&[0.48, 0.49, 0.485])), Verdict::Differs);
        // a wide spread covers the distance
        assert_eq!(verdict(&near, &runs(&[0.45, 0.65])), Verdict::Agrees);
        assert_eq!(verdict(&Rule::AtLeast(4.0), &runs(&[1.3, 1.4])), Verdict::Differs);
        assert_eq!(verdict(&Rule::AtMost(3.0), &runs(&[0.8, 0.9])), Verdict::Agrees);
        let outcomes = |o: &[&str]| Ours::Outcomes(o.iter().map(|s| s.to_string()).collect());
        let gauss = Rule::Outcome("gaussian");
        assert_eq!(verdict(&gauss, &outcomes(&["gaussian", "exponential", "gaussian"])), Verdict::Agrees);
        assert_eq!(verdict(&gauss, &outcomes(&["exponential", "exponential", "gaussian"])), Verdict::Differs);
        assert_eq!(verdict(&gauss, &outcomes(&[])), Verdict::NoResult);
        assert_eq!(verdict(&near, &Ours::Missing("failed".into())), Verdict::NoResult);
        assert_eq!(verdict(&gauss, &runs(&[1.0])), Verdict::NoResult);
        assert_eq!(tally(&["a".into(), "b".into(), "a".into()]), "2 a, 1 b");
    }
}
