//! Histogram of a sample with maximum-likelihood Gaussian and exponential fits, and
//! which of the two the data prefer (Akaike's criterion: −2 ln L + 2k).

use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct GaussianFit {
    pub mean: f64,
    pub std: f64,
    /// mean log-likelihood per sample
    pub log_likelihood: f64,
    /// Kolmogorov–Smirnov distance between the sample and the fit
    pub ks: f64,
}

/// p(x) = exp(−(x − shift)/scale)/scale for x ≥ shift.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct ExponentialFit {
    pub shift: f64,
    pub scale: f64,
    pub log_likelihood: f64,
    pub ks: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    Gaussian,
    Exponential,
}

impl Family {
    /// Its name as results write it.
    pub fn name(self) -> &'static str {
        match self {
            Family::Gaussian => "gaussian",
            Family::Exponential => "exponential",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Fits {
    pub gaussian: GaussianFit,
    pub exponential: ExponentialFit,
    pub best_fit: Family,
}

fn ks_distance(sorted: &[f64], cdf: impl Fn(f64) -> f64) -> f64 {
    let n = sorted.len() as f64;
    sorted
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            let c = cdf(x);
            (c - i as f64 / n).abs().max(((i + 1) as f64 / n - c).abs())
        })
        .fold(0.0, f64::max)
}

/// Fits both families to `sample` (at least 2 values, not all equal).
pub fn fit(sample: &[f64]) -> Option<Fits> {
    let n = sample.len();
    if n < 2 {
        return None;
    }
    let mut sorted = sample.to_vec();
    sorted.sort_by(f64::total_cmp);
    let mean = sample.iter().sum::<f64>() / n as f64;
    let var = sample.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
    if var.is_nan() || var <= 0.0 {
        return None;
    }
    let std = var.sqrt();
    let gaussian = GaussianFit {
        mean,
        std,
        log_likelihood: -0.5 * (2.0 * std::f64::consts::PI * var).ln() - 0.5,
        ks: ks_distance(&sorted, |x| 0.5 * (1.0 + libm::erf((x - mean) / (std * std::f64::consts::SQRT_2)))),
    };
    // MLE of a shifted exponential: shift = minimum, scale = mean − minimum
    let shift = sorted[0];
    let scale = mean - shift;
    let exponential = ExponentialFit {
        shift,
        scale,
        log_likelihood: -scale.ln() - 1.0,
        ks: ks_distance(&sorted, |x| 1.0 - (-(x - shift) / scale).exp()),
    };
    // both families have two parameters: the larger likelihood wins
    let best_fit =
        if exponential.log_likelihood > gaussian.log_likelihood { Family::Exponential } else { Family::Gaussian };
    Some(Fits { gaussian, exponential, best_fit })
}

/// Normalised histogram: (bin centre, density) over `bins` equal bins.
pub fn density(sample: &[f64], bins: usize) -> Vec<(f64, f64)> {
    let (lo, hi) = sample.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    if sample.is_empty() || bins == 0 || hi.is_nan() || hi <= lo {
        return Vec::new();
    }
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0u64; bins];
    for &x in sample {
        counts[(((x - lo) / width) as usize).min(bins - 1)] += 1;
    }
    let norm = 1.0 / (sample.len() as f64 * width);
    counts.iter().enumerate().map(|(k, &c)| (lo + (k as f64 + 0.5) * width, c as f64 * norm)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Exp, Normal};

    #[test]
    fn picks_the_family_the_sample_came_from() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..20 {
            let exp: Vec<f64> = (0..2000).map(|_| 0.5 + Exp::new(2.0).unwrap().sample(&mut rng)).collect();
            let f = fit(&exp).unwrap();
            assert_eq!(f.best_fit, Family::Exponential);
            assert!((f.exponential.scale - 0.5).abs() < 4.0 * 0.5 / (2000f64).sqrt());
            assert!(f.exponential.ks < 1.63 / (2000f64).sqrt(), "KS {} above the 1 % critical value", f.exponential.ks);
            let gauss: Vec<f64> = (0..2000).map(|_| Normal::new(5.0, 1.0).unwrap().sample(&mut rng)).collect();
            let f = fit(&gauss).unwrap();
            assert_eq!(f.best_fit, Family::Gaussian);
            assert!((f.gaussian.mean - 5.0).abs() < 4.0 / (2000f64).sqrt());
            assert!(f.gaussian.ks < 1.63 / (2000f64).sqrt());
        }
    }

    #[test]
    fn density_integrates_to_one() {
        let sample: Vec<f64> = (0..1000).map(|k| (k as f64 * 0.618).fract()).collect();
        let h = density(&sample, 20);
        let width = h[1].0 - h[0].0;
        assert!((h.iter().map(|b| b.1 * width).sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(fit(&[1.0, 1.0, 1.0]).is_none());
    }
}
