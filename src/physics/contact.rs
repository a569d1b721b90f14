//! Contact times: the earliest t in [0, horizon] at which two spheres at relative
//! position `r`, relative velocity `v` and relative acceleration `a` enter contact,
//! i.e. the first downward zero of f(t) = |r + v t + a t²/2|² − σ² (Bannerman et al.
//! 2014). An overlapping pair that approaches collides at t = 0; one that recedes has
//! no event until it approaches again.

use super::Vec3;

/// Contact time with equal accelerations (the quadratic of paper eq. 8, with centre
/// velocities). Cancellation-free root t = (r² − σ²)/(−b + sqrt(b² − v²(r² − σ²))).
/// Returns `None` when there is no contact at or before `horizon` (relative to now).
/// A root it returns has the bits of the same pair's in `PairBatch::earliest`.
#[inline]
pub fn quadratic_contact(r: &Vec3, v: &Vec3, sigma2: f64, horizon: f64) -> Option<f64> {
    let b = r.dot(v);
    if b >= 0.0 {
        return None;
    }
    let f0 = r.norm_squared() - sigma2;
    if f0 <= 0.0 {
        return Some(0.0);
    }
    // The root is at least f0/(−2b) (as sqrt(disc) ≤ −b): cheap rejection beyond the
    // horizon. The margin, far above the root's few ulps of roundoff, makes sure that
    // only roots beyond the horizon are rejected, so that the result is always the
    // computed root's, as in the batch (an error bound: the tests have not met a case
    // that needs it).
    if f0 > -2.0 * b * horizon * (1.0 + 1e-12) {
        return None;
    }
    let v2 = v.norm_squared();
    let disc = b * b - v2 * f0;
    if disc < 0.0 {
        return None;
    }
    let t = entering_root(f0, b, disc);
    (t <= horizon).then_some(t)
}

/// The earlier root of f0 + 2b t + v² t² with f0 > 0, b < 0 and disc = b² − v² f0 ≥ 0,
/// without cancellation.
#[inline(always)]
fn entering_root(f0: f64, b: f64, disc: f64) -> f64 {
    f0 / (disc.sqrt() - b)
}

/// The pair that meets first before `horizon` (the lower index on a tie), and when,
/// taking `pairs` (relative position, relative velocity) one by one through
/// `quadratic_contact`: faster than `PairBatch::earliest` for a few pairs, as most
/// are rejected before the square root, and with the same result.
#[inline(always)]
pub fn earliest_contact(
    pairs: impl IntoIterator<Item = (Vec3, Vec3)>,
    sigma2: f64,
    horizon: f64,
) -> Option<(usize, f64)> {
    let mut earliest = None;
    let mut horizon = horizon;
    for (k, (r, v)) in pairs.into_iter().enumerate() {
        if let Some(t) = quadratic_contact(&r, &v, sigma2, horizon) {
            if t < horizon {
                (horizon, earliest) = (t, Some((k, t)));
            }
        }
    }
    earliest
}

/// f64 in the widest vector used (AVX-512).
pub const LANES: usize = 8;

/// Pairs whose earliest contact is sought together: relative positions and
/// velocities, one array per component, and room for their contact times.
#[derive(Clone, Copy, Debug)]
pub struct PairBatch<const N: usize> {
    r: [[f64; N]; 3],
    v: [[f64; N]; 3],
    times: [f64; N],
}

impl<const N: usize> Default for PairBatch<N> {
    fn default() -> Self {
        const { assert!(N % LANES == 0, "a batch holds whole vectors") };
        PairBatch { r: [[0.0; N]; 3], v: [[0.0; N]; 3], times: [0.0; N] }
    }
}

impl<const N: usize> PairBatch<N> {
    #[inline(always)]
    pub fn set(&mut self, k: usize, r: &Vec3, v: &Vec3) {
        for d in 0..3 {
            self.r[d][k] = r[d];
            self.v[d][k] = v[d];
        }
    }

    /// The pair among the first `n` that meets first before `horizon` (the lower
    /// index on a tie), and when: the earliest of their `quadratic_contact`s, with
    /// the same bits. Every root is computed and then kept or not, without
    /// branches, several at once in the widest vectors the processor has; each lane
    /// does the same IEEE operations in the same order, so every width gives the
    /// same bits. For a few pairs `earliest_contact` is faster.
    #[inline]
    pub fn earliest(&mut self, n: usize, sigma2: f64, horizon: f64) -> Option<(usize, f64)> {
        // whole vectors: the lanes past n hold earlier pairs (or zeros), whose times
        // are computed and ignored
        self.contact_times(n.next_multiple_of(LANES), sigma2);
        let mut best = None;
        let mut horizon = horizon;
        for (k, &t) in self.times[..n].iter().enumerate() {
            if t < horizon {
                (horizon, best) = (t, Some((k, t)));
            }
        }
        best
    }

    /// Contact times of the first `n` pairs (infinity for none).
    #[inline]
    fn contact_times(&mut self, n: usize, sigma2: f64) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx512f") {
                // SAFETY: the processor has just been found to support AVX-512F.
                return unsafe { self.contact_times_avx512(n, sigma2) };
            }
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: the processor has just been found to support AVX2.
                return unsafe { self.contact_times_avx2(n, sigma2) };
            }
        }
        self.contact_times_lanes(n, sigma2);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn contact_times_avx512(&mut self, n: usize, sigma2: f64) {
        self.contact_times_lanes(n, sigma2);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn contact_times_avx2(&mut self, n: usize, sigma2: f64) {
        self.contact_times_lanes(n, sigma2);
    }

    #[inline(always)]
    fn contact_times_lanes(&mut self, n: usize, sigma2: f64) {
        let [rx, ry, rz] = &self.r;
        let [vx, vy, vz] = &self.v;
        for (k, t) in self.times[..n].iter_mut().enumerate() {
            // the operations of quadratic_contact, in its order (nalgebra's dot and
            // norm_squared sum x, y, z from the left)
            let b = rx[k] * vx[k] + ry[k] * vy[k] + rz[k] * vz[k];
            let f0 = rx[k] * rx[k] + ry[k] * ry[k] + rz[k] * rz[k] - sigma2;
            let v2 = vx[k] * vx[k] + vy[k] * vy[k] + vz[k] * vz[k];
            let disc = b * b - v2 * f0;
            let root = entering_root(f0, b, disc.max(0.0));
            let meets = b < 0.0 && (f0 <= 0.0 || disc >= 0.0);
            *t = if !meets {
                f64::INFINITY
            } else if f0 <= 0.0 {
                0.0
            } else {
                root
            };
        }
    }
}

/// Contact time with a relative acceleration `a` (the quartic of paper eq. 9), found
/// without closed forms: the roots of f′ (a cubic), themselves bracketed by the roots
/// of f″, split [0, horizon] into intervals on which f is monotone; the first interval
/// on which f falls from positive to non-positive holds the contact, refined by
/// safeguarded Newton. As |a| → 0 the same steps reduce to the quadratic. An infinite
/// `horizon` is replaced by the Cauchy bound on the roots.
pub fn quartic_contact(r: &Vec3, v: &Vec3, a: &Vec3, sigma2: f64, horizon: f64) -> Option<f64> {
    // f(t) = c0 + c1 t + c2 t² + c3 t³ + c4 t⁴
    let c = [r.norm_squared() - sigma2, 2.0 * r.dot(v), v.norm_squared() + a.dot(r), a.dot(v), 0.25 * a.norm_squared()];
    let horizon = if horizon.is_finite() { horizon } else { cauchy_bound(&c) };
    first_entering_root(&c, horizon)
}

/// Every real root t satisfies |t| ≤ 1 + max |c_i / c_n| (c_n the leading nonzero
/// coefficient); 0 when the polynomial is constant.
fn cauchy_bound(c: &[f64; 5]) -> f64 {
    match c.iter().rposition(|&x| x != 0.0) {
        Some(n) if n > 0 => 1.0 + c[..n].iter().map(|x| (x / c[n]).abs()).fold(0.0, f64::max),
        _ => 0.0,
    }
}

/// First t in [0, horizon] where the polynomial with coefficients `c` (ascending)
/// falls to zero from above, or starts to fall while already non-positive.
pub fn first_entering_root(c: &[f64; 5], horizon: f64) -> Option<f64> {
    if horizon.is_nan() || horizon < 0.0 {
        return None;
    }
    let f = |t: f64| horner(c, t);
    if c[0] <= 0.0 && c[1] < 0.0 {
        return Some(0.0);
    }
    let d1 = derivative(c);
    let mut knots = [0.0; 5];
    let mut n = 0;
    knots[n] = 0.0;
    n += 1;
    for t in roots_in(&d1, 0.0, horizon).iter().flatten() {
        if *t > knots[n - 1] {
            knots[n] = *t;
            n += 1;
        }
    }
    if horizon > knots[n - 1] {
        knots[n] = horizon;
        n += 1;
    }
    let mut f_lo = c[0];
    for w in 0..n.saturating_sub(1) {
        let (lo, hi) = (knots[w], knots[w + 1]);
        let f_hi = f(hi);
        if f_hi < f_lo {
            // f falls on [lo, hi]
            if f_lo <= 0.0 {
                // already in contact and starting to approach again
                return Some(lo);
            }
            if f_hi <= 0.0 {
                return Some(monotone_root(c, lo, hi, f_lo, f_hi));
            }
        }
        f_lo = f_hi;
    }
    None
}

#[inline]
fn horner(c: &[f64], t: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &ci| acc * t + ci)
}

fn derivative(c: &[f64; 5]) -> [f64; 4] {
    [c[1], 2.0 * c[2], 3.0 * c[3], 4.0 * c[4]]
}

/// Real roots of a polynomial of degree ≤ 3 (ascending coefficients) in [lo, hi],
/// ascending, found by isolating them between the roots of its derivative.
fn roots_in(c: &[f64; 4], lo: f64, hi: f64) -> [Option<f64>; 3] {
    let mut out = [None; 3];
    let d = [c[1], 2.0 * c[2], 3.0 * c[3]];
    // roots of the quadratic derivative split [lo, hi] into monotone pieces
    let mut knots = [lo, 0.0, 0.0, 0.0];
    let mut n = 1;
    for t in quadratic_roots(d[2], d[1], d[0]).iter().flatten() {
        if *t > knots[n - 1] && *t < hi {
            knots[n] = *t;
            n += 1;
        }
    }
    knots[n] = hi;
    n += 1;
    let f = |t: f64| horner(c, t);
    let mut found = 0;
    let mut f_lo = f(lo);
    for w in 0..n - 1 {
        let (a, b) = (knots[w], knots[w + 1]);
        let f_hi = f(b);
        if f_lo == 0.0 {
            if found == 0 || out[found - 1] != Some(a) {
                out[found] = Some(a);
                found += 1;
            }
        } else if f_lo.signum() != f_hi.signum() && f_hi != 0.0 {
            out[found] = Some(monotone_root(c, a, b, f_lo, f_hi));
            found += 1;
        }
        f_lo = f_hi;
        if found == 3 {
            break;
        }
    }
    if f_lo == 0.0 && found < 3 && (found == 0 || out[found - 1] != Some(hi)) {
        out[found] = Some(hi);
    }
    out
}

/// Real roots of q2 t² + q1 t + q0, cancellation-free, in ascending order.
fn quadratic_roots(q2: f64, q1: f64, q0: f64) -> [Option<f64>; 2] {
    if q2 == 0.0 {
        return if q1 == 0.0 { [None, None] } else { [Some(-q0 / q1), None] };
    }
    let disc = q1 * q1 - 4.0 * q2 * q0;
    if disc < 0.0 {
        return [None, None];
    }
    let s = -0.5 * (q1 + q1.signum() * disc.sqrt());
    let (x1, x2) = if s == 0.0 { (0.0, 0.0) } else { (s / q2, q0 / s) };
    [Some(x1.min(x2)), Some(x1.max(x2))]
}

/// The single root of a polynomial that is monotone on [lo, hi] with values of
/// opposite sign at the ends (rtsafe: Newton steps kept inside the bracket, bisection
/// when Newton leaves it or converges slowly). Returns the bracket end on the side of
/// `lo`, so a contact is never reported after it happens.
fn monotone_root(c: &[f64], mut lo: f64, mut hi: f64, f_lo: f64, f_hi: f64) -> f64 {
    let lo_positive = f_lo > 0.0;
    let mut t = lo + (hi - lo) * f_lo / (f_lo - f_hi);
    let mut last_width = f64::INFINITY;
    for _ in 0..200 {
        if !(t > lo && t < hi) {
            t = 0.5 * (lo + hi);
        }
        let (ft, dft) = value_and_slope(c, t);
        if ft == 0.0 {
            return t;
        }
        if (ft > 0.0) == lo_positive {
            lo = t;
        } else {
            hi = t;
        }
        let width = hi - lo;
        if width <= 2.0 * f64::EPSILON * hi.abs() || width == 0.0 {
            break;
        }
        let newton = t - ft / dft;
        t = if width < 0.5 * last_width && newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
        last_width = width;
    }
    lo
}

#[inline]
fn value_and_slope(c: &[f64], t: f64) -> (f64, f64) {
    let mut f = 0.0;
    let mut df = 0.0;
    for &ci in c.iter().rev() {
        df = df * t + f;
        f = f * t + ci;
    }
    (f, df)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Each vector width the processor has gives the portable loop's bits.
    #[test]
    fn every_vector_width_gives_the_same_bits() {
        const N: usize = 64;
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut pairs = PairBatch::<N>::default();
        for k in 0..N {
            let r = Vec3::from_fn(|_, _| rng.gen_range(-2.0..2.0));
            let v = Vec3::from_fn(|_, _| rng.gen_range(-1.0..1.0));
            pairs.set(k, &r, &v);
        }
        pairs.contact_times_lanes(N, 1.0);
        let portable = pairs.times;
        assert!(portable.iter().filter(|t| t.is_finite()).count() > 5);
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx512f") {
                // SAFETY: the processor supports AVX-512F (checked above).
                unsafe { pairs.contact_times_avx512(N, 1.0) };
                assert!(pairs.times.iter().zip(&portable).all(|(a, b)| a.to_bits() == b.to_bits()));
            }
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: the processor supports AVX2 (checked above).
                unsafe { pairs.contact_times_avx2(N, 1.0) };
                assert!(pairs.times.iter().zip(&portable).all(|(a, b)| a.to_bits() == b.to_bits()));
            }
        }
    }
}
