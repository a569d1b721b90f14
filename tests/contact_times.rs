//! Contact-time root finding: roots known by construction, grazing (double) roots,
//! tangential starts, vanishing acceleration, and scales from σ = 1e-6 m to 1 m with
//! speeds from 1e-8 to 1e3 m/s. A missed root, a late root (a later entry when an
//! earlier one exists) or a root that is not a zero of f fails the test. The engine's
//! batched quadratic must give the single one's bits.

use granflow::physics::contact::{earliest_contact, quadratic_contact, quartic_contact, PairBatch};
use granflow::physics::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const EPS: f64 = f64::EPSILON;

struct Path {
    r: Vec3,
    v: Vec3,
    a: Vec3,
    sigma: f64,
}

impl Path {
    fn at(&self, t: f64) -> Vec3 {
        self.r + self.v * t + self.a * (0.5 * t * t)
    }
    fn f(&self, t: f64) -> f64 {
        self.at(t).norm_squared() - self.sigma * self.sigma
    }
    fn slope(&self, t: f64) -> f64 {
        2.0 * self.at(t).dot(&(self.v + self.a * t))
    }
    /// Size of the roundoff in f at t: the terms of r(t) squared.
    fn f_roundoff(&self, t: f64) -> f64 {
        let m = self.r.norm() + self.v.norm() * t + 0.5 * self.a.norm() * t * t;
        64.0 * EPS * (m * m + self.sigma * self.sigma)
    }
    /// Earliest grid time in [0, until] where f ≤ 0: an independent check that no
    /// earlier entry was skipped.
    fn first_grid_contact(&self, until: f64, points: usize) -> Option<f64> {
        (0..=points).map(|k| until * k as f64 / points as f64).find(|&t| self.f(t) <= -self.f_roundoff(t))
    }
}

fn unit(rng: &mut ChaCha8Rng) -> Vec3 {
    loop {
        let v = Vec3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
        let n = v.norm();
        if n > 0.1 && n <= 1.0 {
            return v / n;
        }
    }
}

fn log_uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    (rng.gen_range(lo.ln()..hi.ln())).exp()
}

/// A path that touches at `t_hit` entering with normal speed fraction `entry` of `speed`.
fn constructed(rng: &mut ChaCha8Rng, sigma: f64, speed: f64, accel: f64, t_hit: f64, entry: f64) -> Path {
    let k = unit(rng);
    let mut w = unit(rng);
    w -= k * k.dot(&w);
    let w = if w.norm() > 1e-3 { w.normalize() } else { k.cross(&Vec3::x()).normalize() };
    // velocity at contact: inward normal part `entry`, the rest tangential
    let v_hit = speed * (-entry * k + (1.0 - entry * entry).max(0.0).sqrt() * w);
    let a = accel * unit(rng);
    let v0 = v_hit - a * t_hit;
    let r0 = sigma * k - v0 * t_hit - a * (0.5 * t_hit * t_hit);
    Path { r: r0, v: v0, a, sigma }
}

fn check_entry(path: &Path, found: Option<f64>, truth: f64, what: &str) {
    let t = found.unwrap_or_else(|| panic!("{what}: missed the contact at {truth:e}"));
    let tol_f = path.f_roundoff(t);
    assert!(path.f(t).abs() <= tol_f, "{what}: f({t:e}) = {:e} is not a zero (tol {tol_f:e})", path.f(t));
    assert!(path.slope(t) <= tol_f / t.max(1e-300), "{what}: not entering at {t:e}");
    let tol_t = 4.0 * tol_f / path.slope(truth).abs() + 8.0 * EPS * truth;
    assert!(t <= truth + tol_t, "{what}: late root {t:e} > {truth:e} (+{tol_t:e})");
    if t < truth - tol_t {
        // an earlier genuine entry; the grid must agree there is contact before truth
        assert!(path.first_grid_contact(truth, 20_000).is_some(), "{what}: early root {t:e} < {truth:e}");
    }
}

#[test]
fn quadratic_roots_known_by_construction_across_scales() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut cases = 0;
    for &sigma in &[1e-6, 1e-3, 4e-3, 1.0] {
        for &speed in &[1e-8, 1e-4, 1.0, 1e3] {
            for _ in 0..2_000 {
                let t_hit = log_uniform(&mut rng, 1e-4, 30.0) * sigma / speed;
                let entry = log_uniform(&mut rng, 1e-6, 1.0);
                let p = constructed(&mut rng, sigma, speed, 0.0, t_hit, entry);
                if p.f(0.0) <= 0.0 {
                    continue;
                }
                let found = quadratic_contact(&p.r, &p.v, sigma * sigma, f64::INFINITY);
                check_entry(&p, found, t_hit, "quadratic");
                // the same with a horizon just before the contact reports nothing
                assert_eq!(quadratic_contact(&p.r, &p.v, sigma * sigma, t_hit * (1.0 - 1e-6)), None);
                cases += 1;
            }
        }
    }
    assert!(cases > 25_000, "only {cases} cases");
}

#[test]
fn quartic_roots_known_by_construction_across_scales() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut cases = 0;
    let mut earlier = 0;
    for &sigma in &[1e-6, 1e-3, 4e-3, 1.0] {
        for &speed in &[1e-8, 1e-4, 1.0, 1e3] {
            for &accel_ratio in &[1e-3, 1.0, 30.0] {
                for _ in 0..400 {
                    // acceleration scaled so that it bends the path on the time scale of the hit
                    let t_hit = log_uniform(&mut rng, 1e-3, 10.0) * sigma / speed;
                    let accel = accel_ratio * speed / t_hit;
                    let entry = log_uniform(&mut rng, 1e-3, 1.0);
                    let p = constructed(&mut rng, sigma, speed, accel, t_hit, entry);
                    if p.f(0.0) <= 0.0 {
                        continue;
                    }
                    let found = quartic_contact(&p.r, &p.v, &p.a, sigma * sigma, 2.0 * t_hit);
                    if found.is_some_and(|t| t < t_hit * (1.0 - 1e-6)) {
                        earlier += 1;
                    }
                    check_entry(&p, found, t_hit, "quartic");
                    cases += 1;
                }
            }
        }
    }
    assert!(cases > 15_000, "only {cases} cases");
    // curved paths that cross the sphere before the constructed entry exist, and were found
    assert!(earlier > 0);
}

#[test]
fn quartic_matches_quadratic_as_acceleration_vanishes() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..5_000 {
        let sigma = 4e-3;
        let t_hit = log_uniform(&mut rng, 1e-3, 10.0) * sigma;
        let entry = rng.gen_range(0.01..1.0);
        let p = constructed(&mut rng, sigma, 1.0, 0.0, t_hit, entry);
        if p.f(0.0) <= 0.0 {
            continue;
        }
        let quad = quadratic_contact(&p.r, &p.v, sigma * sigma, f64::INFINITY).unwrap();
        for &tiny in &[0.0, 1e-300, 1e-20, 1e-9] {
            let a = unit(&mut rng) * tiny;
            let quart = quartic_contact(&p.r, &p.v, &a, sigma * sigma, 100.0 * t_hit).unwrap();
            assert!((quart - quad).abs() <= 1e-9 * quad + 1e-12 * t_hit, "a = {tiny:e}: {quart:e} vs {quad:e}");
        }
    }
}

#[test]
fn grazing_double_roots() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..2_000 {
        let sigma = 4e-3;
        let t_hit = rng.gen_range(0.1..2.0) * sigma;
        // exact tangency: the straight path touches and leaves; no impulse is needed,
        // reporting the touch or nothing are both right, but never a time far from it
        let p = constructed(&mut rng, sigma, 1.0, 0.0, t_hit, 0.0);
        if let Some(t) = quadratic_contact(&p.r, &p.v, sigma * sigma, f64::INFINITY) {
            assert!((t - t_hit).abs() <= 1e-6 * t_hit, "graze at {t:e} vs {t_hit:e}");
        }
        if let Some(t) = quartic_contact(&p.r, &p.v, &Vec3::zeros(), sigma * sigma, 10.0 * t_hit) {
            assert!((t - t_hit).abs() <= 1e-6 * t_hit);
        }
        // barely entering: must be found near the tangency
        let p = constructed(&mut rng, sigma, 1.0, 0.0, t_hit, 1e-5);
        let t = quadratic_contact(&p.r, &p.v, sigma * sigma, f64::INFINITY).expect("near-graze missed");
        assert!((t - t_hit).abs() <= 1e-3 * t_hit);
        let p = constructed(&mut rng, sigma, 1.0, 1e-3, t_hit, 1e-5);
        let t = quartic_contact(&p.r, &p.v, &p.a, sigma * sigma, 10.0 * t_hit).expect("near-graze missed (quartic)");
        assert!((t - t_hit).abs() <= 1e-2 * t_hit);
    }
}

#[test]
fn curved_graze_from_outside_has_no_entry() {
    // a path bent by a that touches the sphere once from outside: f ≥ 0 with a double root
    let sigma = 1.0;
    let k = Vec3::z();
    // at t = 1: r = σk, v ⟂ k, acceleration pointing away from the sphere
    let a = Vec3::new(0.0, 0.0, 2.0);
    let v_hit = Vec3::new(1.0, 0.0, 0.0);
    let v0 = v_hit - a;
    let r0 = sigma * k - v0 - a * 0.5;
    let p = Path { r: r0, v: v0, a, sigma };
    assert!(p.f(0.0) > 0.0);
    if let Some(t) = quartic_contact(&p.r, &p.v, &p.a, sigma * sigma, 5.0) {
        assert!((t - 1.0).abs() < 1e-6, "reported {t}");
    }
}

#[test]
fn tangential_starts() {
    let sigma = 4e-3;
    let s2 = sigma * sigma;
    let r = Vec3::new(sigma, 0.0, 0.0);
    let entering = Vec3::new(-1.0, 0.3, 0.0);
    let leaving = Vec3::new(1.0, 0.3, 0.0);
    assert_eq!(quadratic_contact(&r, &entering, s2, 1.0), Some(0.0));
    assert_eq!(quadratic_contact(&r, &leaving, s2, 1.0), None);
    assert_eq!(quartic_contact(&r, &entering, &Vec3::zeros(), s2, 1.0), Some(0.0));
    assert_eq!(quartic_contact(&r, &leaving, &Vec3::zeros(), s2, 1.0), None);
    // overlapping by roundoff: approaching collides now, receding has no event
    let inside = r * (1.0 - 1e-12);
    assert_eq!(quadratic_contact(&inside, &entering, s2, 1.0), Some(0.0));
    assert_eq!(quadratic_contact(&inside, &leaving, s2, 1.0), None);
    // leaving, then pulled back by the relative acceleration: the re-entry is found
    let g = Vec3::new(-9.81, 0.0, 0.0);
    let v = Vec3::new(0.1, 0.0, 0.0);
    let t = quartic_contact(&r, &v, &g, s2, 1.0).expect("re-entry");
    // x(t) = σ + 0.1 t − 9.81 t²/2 returns to σ at t = 0.2/9.81
    assert!((t - 0.2 / 9.81).abs() < 1e-12, "{t}");
    // overlapping, receding, then turned around inside: the event is the turning point
    let t = quartic_contact(&inside, &v, &g, s2, 1.0).expect("turn inside");
    assert!(t > 0.0 && t <= 0.2 / 9.81);
}

/// The engine seeks a neighbourhood's earliest contact one by one for a few pairs
/// (with the shrinking horizon cutting the search short) and in vectors for more;
/// both must be the earliest of the single-pair function's roots with no horizon,
/// bit for bit, the lower index on a tie, for entering, receding,
/// touching, overlapping and grazing pairs across scales, batches of every size and
/// horizons that cut through the batch.
#[test]
fn batched_earliest_contact_is_the_single_pair_function_s() {
    const N: usize = 64;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut met, mut missed, mut cut) = (0, 0, 0);
    for batch in 0..2_000 {
        let sigma = [1e-6, 1e-3, 1.0][batch % 3];
        let speed = [1e-8, 1.0, 1e3][batch / 3 % 3];
        let s2 = sigma * sigma;
        let len = 1 + batch % N;
        let mut pairs = PairBatch::<N>::default();
        let mut single = Vec::with_capacity(len);
        let mut motions = Vec::with_capacity(len);
        for k in 0..len {
            let (r, v) = match (k + batch) % 5 {
                // entering at a known time
                0 => {
                    let t_hit = log_uniform(&mut rng, 1e-4, 30.0) * sigma / speed;
                    let entry = log_uniform(&mut rng, 1e-6, 1.0);
                    let p = constructed(&mut rng, sigma, speed, 0.0, t_hit, entry);
                    (p.r, p.v)
                }
                // touching or overlapping by roundoff, either way
                1 => {
                    let depth = 1e-12 * rng.gen_range(0.0..2.0);
                    (unit(&mut rng) * sigma * (1.0 - depth), unit(&mut rng) * speed)
                }
                // grazing: moving along the tangent at distance σ
                2 => {
                    let k = unit(&mut rng);
                    let mut w = unit(&mut rng);
                    w -= k * k.dot(&w);
                    (k * sigma - w.normalize() * sigma * 3.0, w.normalize() * speed)
                }
                // at rest relative to each other, as a particle is to itself
                3 => (unit(&mut rng) * sigma * rng.gen_range(0.0..2.0), Vec3::zeros()),
                // anywhere nearby
                _ => {
                    let distance = sigma * rng.gen_range(0.5..3.0);
                    (unit(&mut rng) * distance, unit(&mut rng) * speed)
                }
            };
            pairs.set(k, &r, &v);
            motions.push((r, v));
            single.push(quadratic_contact(&r, &v, s2, f64::INFINITY).unwrap_or(f64::INFINITY));
        }
        // no horizon, or one among the roots found
        let finite: Vec<f64> = single.iter().copied().filter(|t| t.is_finite()).collect();
        let horizon =
            if batch % 2 == 0 || finite.is_empty() { f64::INFINITY } else { finite[rng.gen_range(0..finite.len())] };
        let mut expected = None;
        for (k, &t) in single.iter().enumerate() {
            if t < expected.map_or(horizon, |(_, best)| best) {
                expected = Some((k, t));
            }
        }
        let expected = expected.map(|(k, t)| (k, t.to_bits()));
        let batched = pairs.earliest(len, s2, horizon);
        assert_eq!(batched.map(|(k, t)| (k, t.to_bits())), expected, "batch {batch} of {len}, in vectors");
        let one_by_one = earliest_contact(motions, s2, horizon);
        assert_eq!(one_by_one.map(|(k, t)| (k, t.to_bits())), expected, "batch {batch} of {len}, one by one");
        met += finite.len();
        missed += len - finite.len();
        cut += usize::from(horizon.is_finite() && expected.is_none());
    }
    assert!(met > 10_000 && missed > 10_000 && cut > 50, "{met} meeting, {missed} not, {cut} cut by the horizon");
}
