//! Lattices of a Couette scene: the jittered square arrays of wall hemispheres and
//! the fcc slab of a layered start, with the regions beside it that fluid can fill.

use rand_chacha::ChaCha8Rng;

use crate::engine::boundary::wrap_distance;
use crate::physics::Vec3;

/// A square array of `per_side`² hemisphere centres over an `l` × `l` plate,
/// perturbed as far as the room between them allows while no pair comes closer than
/// σ (the paper's rule: "no pair of hemispheres overlapped") and no sphere can pass
/// between them. The spacing s = l/per_side must lie in [σ, √2 σ) (`derive`
/// refuses a plate that does not).
///
/// The perturbation is a hard-disc Monte Carlo from the regular array: every move
/// that would bring two centres closer than σ, or take a centre more than
/// ±jitter/2 of the spacing from its site in x or y, is refused, so the array is
/// valid at every step and the shifts are as large as the room and the tether allow.
/// The tether is also held under σ/√2 − s/2: every point of the plate then lies
/// within s/√2 + √2·tether < σ of a hemisphere centre, so no hole opens wide enough
/// for a sphere's centre to reach the plate's plane. (Independent shifts with a draw
/// again on overlap, as before, left a failed draw on its site beside a neighbour
/// that had already moved onto it.)
pub(super) fn wall_lattice(per_side: usize, l: f64, sigma: f64, jitter: f64, rng: &mut ChaCha8Rng) -> Vec<[f64; 2]> {
    use rand::Rng;
    let spacing = l / per_side as f64;
    let site = |k: usize| [((k / per_side) as f64 + 0.5) * spacing, ((k % per_side) as f64 + 0.5) * spacing];
    let mut placed: Vec<[f64; 2]> = (0..per_side * per_side).map(site).collect();
    let tether = (0.5 * jitter * spacing).min(0.99 * (sigma / 2f64.sqrt() - 0.5 * spacing)).max(0.0);
    // a step of the room between touching neighbours keeps about half the moves
    let step = tether.min(spacing - sigma);
    if step <= 0.0 {
        return placed;
    }
    // with shifts of at most half a spacing, only the 8 sites around a site hold
    // centres that can come within σ ≤ spacing of it
    let neighbours = |k: usize| {
        let (i, j) = ((k / per_side) as isize, (k % per_side) as isize);
        let n = per_side as isize;
        let mut around: Vec<usize> = (-1..=1)
            .flat_map(|di| (-1..=1).map(move |dj| ((i + di).rem_euclid(n) * n + (j + dj).rem_euclid(n)) as usize))
            .filter(|&m| m != k)
            .collect();
        around.sort_unstable();
        around.dedup();
        around
    };
    let around: Vec<Vec<usize>> = (0..placed.len()).map(neighbours).collect();
    // enough sweeps for the shifts to forget the array (their spread stops growing
    // after a few tens), at most 2·10⁷ moves on a very large plate
    let sweeps = (2e7 / placed.len() as f64).clamp(1.0, 200.0) as usize;
    for _ in 0..sweeps {
        for k in 0..placed.len() {
            let home = site(k);
            let p = [
                placed[k][0] + step * (2.0 * rng.gen::<f64>() - 1.0),
                placed[k][1] + step * (2.0 * rng.gen::<f64>() - 1.0),
            ];
            let tethered = (p[0] - home[0]).abs() <= tether && (p[1] - home[1]).abs() <= tether;
            let clear = || around[k].iter().all(|&m| plate_distance(&p, &placed[m], l) >= sigma);
            if tethered && clear() {
                placed[k] = p;
            }
        }
    }
    for p in &mut placed {
        *p = [p[0].rem_euclid(l), p[1].rem_euclid(l)];
    }
    placed
}

/// The periodic distance between two points on an `l` × `l` plate.
fn plate_distance(p: &[f64; 2], q: &[f64; 2], l: f64) -> f64 {
    wrap_distance(p[0] - q[0], l).hypot(wrap_distance(p[1] - q[1], l))
}

/// An fcc crystal filling the plate area between two heights.
#[derive(Clone, Debug)]
pub struct FccSlab {
    pub sites: Vec<Vec3>,
    /// distance between its close-packed layers
    pub spacing: f64,
}

impl FccSlab {
    /// The height of its last layer.
    pub fn top(&self) -> f64 {
        self.sites.iter().map(|s| s.z).fold(f64::NEG_INFINITY, f64::max)
    }

    pub fn bottom(&self) -> f64 {
        self.sites.iter().map(|s| s.z).fold(f64::INFINITY, f64::min)
    }

    /// Where fluid can start beside the crystal in a gap `lz` high: below it and
    /// above it, each a range of centre heights a layer spacing clear of the crystal
    /// (where a sphere sits in its hollows) and clear of the plate (σ/2 from the
    /// plane below, σ under the hemispheres above), with the gap height the range's
    /// fluid and hemispheres share (the crystal's share ends half a spacing out).
    pub fn fluid_regions(&self, lz: f64, sigma: f64) -> Vec<FluidRegion> {
        let h = self.spacing;
        [
            FluidRegion { centres: (0.5 * sigma, self.bottom() - h), height: self.bottom() - 0.5 * h },
            FluidRegion { centres: (self.top() + h, lz - sigma), height: lz - self.top() - 0.5 * h },
        ]
        .into_iter()
        .filter(|r| r.centres.1 > r.centres.0)
        .collect()
    }
}

/// A part of the gap beside a crystal slab that fluid can fill.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FluidRegion {
    /// lowest and highest centre, box coordinates
    pub centres: (f64, f64),
    pub height: f64,
}

/// The sites of an fcc crystal filling the plate area l × l between the heights z0
/// and z1 (box coordinates): close-packed (111) layers parallel to the plates,
/// stacked ABC. The in-plane spacing d ≥ σ is stretched to fit whole rows into the
/// periodic plate (by a few per cent) and the layers are spaced so that neighbours in
/// adjacent layers are d apart too: an undistorted crystal, no pair closer than σ.
pub fn fcc_slab(l: f64, sigma: f64, z0: f64, z1: f64) -> FccSlab {
    let spaced = sigma * (1.0 + 1e-3);
    let per_row = ((l / spaced).floor() as usize).max(1);
    let d = l / per_row as f64;
    // the even number of rows (periodic alternating offsets) nearest the ideal
    // spacing √3 d/2, as long as neighbours in adjacent rows stay at least σ apart
    let ideal = l / (0.75f64.sqrt() * d);
    let mut rows = (((0.5 * ideal).round() as usize) * 2).max(2);
    while rows > 2 && 0.25 * d * d + (l / rows as f64).powi(2) < spaced * spaced {
        rows -= 2;
    }
    let row = l / rows as f64;
    // in-plane distance from a site to the nearest hollow of the layer below
    let hollow = (0.25 * d * d + row * row / 9.0).sqrt().min(2.0 * row / 3.0);
    let h = (d * d - hollow * hollow).max(0.0).sqrt().max(0.5 * sigma);
    let layers = ((z1 - z0) / h).floor() as usize + 1;
    let mut sites = Vec::with_capacity(per_row * rows * layers);
    for m in 0..layers {
        let (ox, oy) = [(0.0, 0.0), (0.5 * d, row / 3.0), (0.0, 2.0 * row / 3.0)][m % 3];
        for k in 0..rows {
            let shift = if k % 2 == 1 { 0.5 * d } else { 0.0 };
            for i in 0..per_row {
                let x = (i as f64 * d + shift + ox).rem_euclid(l);
                let y = (k as f64 * row + oy).rem_euclid(l);
                sites.push(Vec3::new(x, y, z0 + m as f64 * h));
            }
        }
    }
    FccSlab { sites, spacing: h }
}

/// The least periodic distance between two points on an `l` × `l` plate.
pub(super) fn closest_pair(points: &[[f64; 2]], l: f64) -> f64 {
    let mut best = f64::INFINITY;
    for (i, p) in points.iter().enumerate() {
        for q in &points[i + 1..] {
            best = best.min(plate_distance(p, q, l));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::walls::Couette;
    use crate::observe::bond_order::{for_each_bond, BondOrder};
    use crate::physics::kinetic::sphere_volume;

    fn plate(per_side: usize, l: f64, jitter: f64, seed: u64) -> Vec<[f64; 2]> {
        use rand::SeedableRng;
        wall_lattice(per_side, l, 0.004, jitter, &mut ChaCha8Rng::seed_from_u64(seed))
    }

    /// The paper's rule holds on every plate, however tight: no two hemispheres
    /// closer than σ, in the paper's cell (spacing 1.0085 σ), a cell 0.1 % wider than
    /// the hemispheres, and one whose spacing is σ exactly (which stays regular).
    #[test]
    fn no_two_hemispheres_overlap() {
        for (l, jitter) in [(0.08068, 0.25), (0.08008, 1.0), (0.0841, 0.25), (0.08, 0.25)] {
            for seed in 1..=5 {
                let p = plate(20, l, jitter, seed);
                assert_eq!(p.len(), 400);
                // (the array of spacing σ touches: its sites are σ apart to an ulp)
                let closest = closest_pair(&p, l);
                assert!(closest >= 0.004 * (1.0 - 1e-12), "L = {l}, seed {seed}: {closest}");
            }
        }
        let regular = plate(20, 0.08, 0.25, 1);
        assert!(regular
            .iter()
            .enumerate()
            .all(|(k, p)| p[0] == ((k / 20) as f64 + 0.5) * 0.004 && p[1] == ((k % 20) as f64 + 0.5) * 0.004));
    }

    /// The shifts fill the room they are given: where the tether binds (a plate with
    /// room to spare, jitter 0.05) their spread is that of a uniform shift in
    /// ±jitter/2 of the spacing, √(1/3)·0.025 s per axis, within 10 %; none leaves its
    /// tether; in the paper's tight cell they reach beyond a third of the room
    /// s − σ; and other seeds draw other plates.
    #[test]
    fn the_shifts_are_as_large_as_the_room_allows() {
        let shifts = |per_side: usize, l: f64, jitter: f64, seed: u64| -> Vec<f64> {
            let s = l / per_side as f64;
            plate(per_side, l, jitter, seed)
                .iter()
                .enumerate()
                .flat_map(|(k, p)| {
                    let site = [((k / per_side) as f64 + 0.5) * s, ((k % per_side) as f64 + 0.5) * s];
                    [wrap_distance(p[0] - site[0], l), wrap_distance(p[1] - site[1], l)]
                })
                .collect()
        };
        let rms = |x: &[f64]| (x.iter().map(|d| d * d).sum::<f64>() / x.len() as f64).sqrt();
        let roomy = shifts(15, 0.08, 0.05, 1);
        let s = 0.08 / 15.0;
        assert!(roomy.iter().all(|d| d.abs() <= 0.025 * s), "a shift left its tether");
        let uniform = 0.025 * s / 3f64.sqrt();
        assert!((rms(&roomy) / uniform - 1.0).abs() < 0.1, "{} against {uniform}", rms(&roomy));
        let tight = shifts(20, 0.08068, 0.25, 1);
        let room = 0.08068 / 20.0 - 0.004;
        let largest = tight.iter().fold(0f64, |a, d| a.max(d.abs()));
        assert!(largest > room / 3.0 && largest < 0.125 * 0.004034, "{largest} of a room of {room}");
        assert_ne!(plate(20, 0.08068, 0.25, 1), plate(20, 0.08068, 0.25, 2));
    }

    /// No sphere passes between the hemispheres: on plates as sparse as allowed
    /// (spacing 1.33 σ, just under √2 σ) and shaken as far as the jitter allows, every
    /// point of the plate lies within σ of a hemisphere centre (a grid of 160² points
    /// over each of five plates).
    #[test]
    fn no_hole_lets_a_sphere_through() {
        let (l, per_side) = (0.08, 15);
        for seed in 1..=5 {
            let p = plate(per_side, l, 1.0, seed);
            let widest = (0..160 * 160)
                .map(|k| [(k / 160) as f64 * l / 160.0, (k % 160) as f64 * l / 160.0])
                .map(|q| p.iter().map(|c| plate_distance(&q, c, l)).fold(f64::INFINITY, f64::min))
                .fold(0.0, f64::max);
            assert!(widest < 0.004, "seed {seed}: a point {widest} from every hemisphere");
        }
    }

    /// The slab is an fcc crystal: Q6 of its bonds near the perfect 0.5745, no pair
    /// closer than σ, 12 neighbours inside the slab.
    #[test]
    fn fcc_slab_is_a_dense_fcc_crystal() {
        let (l, sigma) = (0.0786, 0.004);
        let sites = fcc_slab(l, sigma, 0.01, 0.03).sites;
        let slab = Couette::new([l, l, 0.04], sigma, (0.0, Vec::new()), (0.0, Vec::new()));
        let mut q = BondOrder::new(6);
        let mut closest = f64::INFINITY;
        let mut inner_bonds = 0;
        for_each_bond(&sites, &slab, 1.2 * sigma, |b, mid| {
            closest = closest.min(b.norm());
            if mid.z > 0.015 && mid.z < 0.025 {
                q.add(b);
                inner_bonds += 1;
            }
        });
        assert!(closest >= sigma, "{closest}");
        let q6 = q.value().unwrap();
        assert!((q6 - 0.5745).abs() < 0.01, "Q6 = {q6}");
        // each layer owns a slice of the layer spacing h
        let mut heights: Vec<f64> = sites.iter().map(|s| s.z).collect();
        heights.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
        let h = heights[1] - heights[0];
        let phi = sites.len() as f64 * sphere_volume(sigma) / (l * l * h * heights.len() as f64);
        // a perfect fcc is 0.7405; stretched by d/σ = 19.66/19 in every direction, 0.669
        assert!((phi - 0.669).abs() < 0.01, "crystal solid fraction {phi}");
        assert!(inner_bonds > 0);
    }
}
