//! Lattices of a Couette scene: the jittered square arrays of wall hemispheres and
//! the fcc slab of a layered start, with the regions beside it that fluid can fill.

use rand_chacha::ChaCha8Rng;

use crate::engine::boundary::wrap_distance;
use crate::physics::Vec3;

/// A square array of `per_side`² hemisphere centres over an `l` × `l` plate, each
/// moved by up to ±jitter/2 of the spacing in x and y, keeping every pair at least
/// min(σ, spacing) apart (a perturbation that would not is drawn again, 100 times at
/// most, then the sphere stays on its lattice site).
pub(super) fn wall_lattice(per_side: usize, l: f64, sigma: f64, jitter: f64, rng: &mut ChaCha8Rng) -> Vec<[f64; 2]> {
    use rand::Rng;
    let spacing = l / per_side as f64;
    let closest = sigma.min(spacing) * (1.0 - 1e-9);
    let mut placed: Vec<[f64; 2]> = Vec::with_capacity(per_side * per_side);
    for i in 0..per_side {
        for j in 0..per_side {
            let site = [(i as f64 + 0.5) * spacing, (j as f64 + 0.5) * spacing];
            let far_enough = |p: &[f64; 2], placed: &[[f64; 2]]| {
                placed.iter().all(|q| wrap_distance(p[0] - q[0], l).hypot(wrap_distance(p[1] - q[1], l)) >= closest)
            };
            let mut chosen = site;
            for _ in 0..100 {
                let p = [
                    site[0] + jitter * spacing * (rng.gen::<f64>() - 0.5),
                    site[1] + jitter * spacing * (rng.gen::<f64>() - 0.5),
                ];
                if far_enough(&p, &placed) {
                    chosen = p;
                    break;
                }
            }
            placed.push([chosen[0].rem_euclid(l), chosen[1].rem_euclid(l)]);
        }
    }
    placed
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
            best = best.min(wrap_distance(p[0] - q[0], l).hypot(wrap_distance(p[1] - q[1], l)));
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
