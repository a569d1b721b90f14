//! What the paper states, and how closely ours must agree: every value of the
//! paper and every tolerance the report checks against, in one table. Each claim
//! of the report names one of these.

/// How ours is judged against the paper.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Rule {
    /// |ours − value| ≤ tolerance + 2 standard errors
    Near { value: f64, tolerance: f64 },
    /// ours ≥ value − 2 standard errors
    AtLeast(f64),
    /// ours ≤ value + 2 standard errors
    AtMost(f64),
    /// the most common outcome over the runs is this one (a PDF's family, melts or
    /// keeps its order, the plate the crystal forms on)
    Outcome(&'static str),
}

impl Rule {
    /// The rule in words, for the table.
    pub(super) fn words(&self) -> String {
        match self {
            Rule::Near { value, tolerance } => format!("within {tolerance} + 2 s.e. of {value}"),
            Rule::AtLeast(v) => format!("at least {v} (2 s.e.)"),
            Rule::AtMost(v) => format!("at most {v} (2 s.e.)"),
            Rule::Outcome(o) => format!("most runs: {o}"),
        }
    }
}

/// A value the paper gives (as its text says it) and the rule ours is held to.
#[derive(Clone, Copy, Debug)]
pub(super) struct Paper {
    pub(super) says: &'static str,
    pub(super) rule: Rule,
}

const fn outcome(says: &'static str, most: &'static str) -> Paper {
    Paper { says, rule: Rule::Outcome(most) }
}

// sec. 3.1 and figs. 2–3: the start
/// Q6 of the ordered region (tolerance: the spread of independent starts)
pub(super) const START_Q6: Paper =
    Paper { says: "0.5712 (fcc: 0.574)", rule: Rule::Near { value: 0.5712, tolerance: 0.01 } };
pub(super) const START_ONE_PLATE: Paper = outcome("one plate", "one plate");
/// its extent in Z*, 0.01 to 0.2 (tolerance: one layer)
pub(super) const START_EXTENT: Paper = Paper { says: "0.19", rule: Rule::Near { value: 0.19, tolerance: 0.04 } };
/// the solid-like share of the quasi-fluid beside it: few
pub(super) const START_FLUID: Paper = Paper { says: "(a fluid: few)", rule: Rule::AtMost(0.2) };

// figs. 4–5: the central test
pub(super) const ROUGH_MELTS: Paper = outcome("melts", "melts");
pub(super) const SMOOTH_KEEPS: Paper = outcome("keeps its order", "keeps its order");
/// fig. 4a's plateaus of steel (μ 0.123) and glass (μ 0.41)
pub(super) const STEEL_PLATEAU: Paper = Paper { says: "0.414", rule: Rule::Near { value: 0.414, tolerance: 0.01 } };
pub(super) const GLASS_PLATEAU: Paper = Paper { says: "0.422", rule: Rule::Near { value: 0.422, tolerance: 0.01 } };
pub(super) const GAUSSIAN: Paper = outcome("Gaussian", "gaussian");
pub(super) const EXPONENTIAL: Paper = outcome("exponential", "exponential");
/// fig. 5a's largest P* over its mean (experiments: about 10)
pub(super) const PEAK_CRYSTAL: Paper = Paper { says: "about 5 (experiments: about 10)", rule: Rule::AtLeast(4.0) };

// figs. 6–7: shear rates
pub(super) const MELTS: Paper = outcome("melts", "melts");

// figs. 8–9: spectra (a line at least 3 binary orders above white noise's largest)
pub(super) const PERIODIC: Paper = Paper { says: "periodic", rule: Rule::AtLeast(3.0) };
pub(super) const WHITE: Paper = Paper { says: "white noise", rule: Rule::AtMost(3.0) };

// figs. 10–11: gravity
pub(super) const SETTLES_SMOOTH: Paper = Paper { says: "3", rule: Rule::AtMost(3.0) };
pub(super) const SETTLES_ROUGH: Paper = Paper { says: "2", rule: Rule::AtMost(2.0) };
pub(super) const FLOWING_LAYERS: Paper = Paper { says: "3–4", rule: Rule::Near { value: 3.5, tolerance: 0.5 } };
pub(super) const GRAVITY_Q6: Paper = Paper { says: "0.065", rule: Rule::Near { value: 0.065, tolerance: 0.02 } };
/// sec. 4's conclusion for its gravity runs
pub(super) const PEAK_BOTTOM: Paper = Paper { says: "about 5", rule: Rule::AtLeast(4.0) };

// fig. 1: free times
pub(super) const SHORT_FREE_TIMES: Paper = Paper { says: "less than 3 %", rule: Rule::AtMost(0.03) };
