//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod process;
pub mod server;

use granflow::job::{self, Control, Outcome};
use granflow::spec::{Capacity, JobSpec};

/// Mass 1 for σ = 1: ρ = 6/π.
pub const UNIT_DENSITY: f64 = 6.0 / std::f64::consts::PI;

/// The spec, with `run.search` set for box and couette when GRANFLOW_TEST_SEARCH
/// names one (`cells` or `lists`) and the test names none: so the physics suites run
/// on either engine.
pub fn spec(json: serde_json::Value) -> JobSpec {
    let forced = std::env::var("GRANFLOW_TEST_SEARCH").ok().filter(|_| json.pointer("/run/search").is_none());
    let mut spec: JobSpec = serde_json::from_value(json).expect("test spec parses");
    if let Some(search) = forced {
        let search =
            serde_json::from_value(serde_json::Value::String(search)).expect("GRANFLOW_TEST_SEARCH: cells or lists");
        if spec.scene.kind != granflow::spec::SceneKind::LeesEdwards {
            spec.run.search = search;
        }
    }
    spec
}

pub fn run(json: serde_json::Value) -> Outcome {
    job::run(&spec(json), Capacity::default(), None, &mut |_| Control::Continue).expect("scene builds")
}

/// Mean and standard error of the mean.
pub fn mean_se(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// The two-sided 10⁻³ quantile of Student's t for the mean of `samples` values
/// (samples − 1 degrees of freedom): a bound of this many standard errors fails a
/// correct result once in a thousand runs. (4 standard errors over 4 seeds would
/// fail 2.8 % of them.)
pub fn t_999(samples: usize) -> f64 {
    const QUANTILES: [f64; 10] = [636.6, 31.60, 12.92, 8.610, 6.869, 5.959, 5.408, 5.041, 4.781, 4.587];
    match samples {
        0 | 1 => f64::INFINITY,
        // past 10 degrees of freedom the tenth's quantile bounds the rest (normal: 3.29)
        n => QUANTILES.get(n - 2).copied().unwrap_or(QUANTILES[9]),
    }
}

/// Least-squares slope of y against x.
pub fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    sxy / sxx
}
