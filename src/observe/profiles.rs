//! Profiles across the gap, layer by layer: solid fraction (exact volume of each
//! sphere inside each layer), mean streamwise velocity of the centres in each layer,
//! the bond order Q6 of the neighbour shells of the centres in each layer, and the
//! share of those centres that are solid-like.

use super::bond_order::{for_each_bond, BondOrder};
use crate::engine::boundary::Boundary;
use crate::physics::Vec3;

/// One layer of a profile.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layer {
    /// layer centre, box coordinates
    pub z: f64,
    pub solid_fraction: f64,
    /// mean v_x of the centres in the layer; none when no centre lies in it
    pub vx: Option<f64>,
    /// velocity variance per component about the layer's mean velocity, m²/s²;
    /// none with fewer than two centres
    pub temperature: Option<f64>,
    /// Q6 over the bonds of the centres in the layer (their neighbour shells);
    /// none without such bonds
    pub q6: Option<f64>,
    /// the share of the layer's centres flagged in `solid`; none without centres
    pub solid_like: Option<f64>,
    /// the centres in the layer
    pub centres: usize,
}

/// Volume of a sphere of radius `a` centred at `zc` between the planes z0 < z1.
fn slice_volume(a: f64, zc: f64, z0: f64, z1: f64) -> f64 {
    let lo = (z0 - zc).max(-a);
    let hi = (z1 - zc).min(a);
    if hi <= lo {
        return 0.0;
    }
    // ∫ π (a² − u²) du
    std::f64::consts::PI * (a * a * (hi - lo) - (hi.powi(3) - lo.powi(3)) / 3.0)
}

/// `bins` layers over [0, lz].
#[derive(Clone, Copy, Debug)]
pub struct Layers {
    pub lz: f64,
    pub bins: usize,
}

impl Layers {
    fn height(&self) -> f64 {
        self.lz / self.bins as f64
    }

    /// The layer holding height z (clamped to the first and last).
    fn of(&self, z: f64) -> usize {
        ((z / self.height()).floor().max(0.0) as usize).min(self.bins - 1)
    }
}

/// The profile of particles at `positions` with `velocities`, over plates of `area`;
/// Q6 from bonds shorter than `cutoff` (nearest image through `boundary`), and the
/// share of the centres flagged in `solid` (solid-like; none flagged when empty).
#[allow(clippy::too_many_arguments)]
pub fn profile(
    positions: &[Vec3],
    velocities: &[Vec3],
    solid: &[bool],
    sigma: f64,
    area: f64,
    layers: Layers,
    boundary: &impl Boundary,
    cutoff: f64,
) -> Vec<Layer> {
    let (h, bins) = (layers.height(), layers.bins);
    let a = 0.5 * sigma;
    let mut volume = vec![0.0; bins];
    // Σv, Σ|v|² and the count of the centres in each layer
    let mut moments = vec![(Vec3::zeros(), 0.0, 0usize); bins];
    let mut solid_centres = vec![0usize; bins];
    for (i, (r, v)) in positions.iter().zip(velocities).enumerate() {
        let (first, last) = (layers.of(r.z - a), layers.of(r.z + a));
        for (k, vol) in volume.iter_mut().enumerate().take(last + 1).skip(first) {
            *vol += slice_volume(a, r.z, k as f64 * h, (k + 1) as f64 * h);
        }
        let m = &mut moments[layers.of(r.z)];
        m.0 += v;
        m.1 += v.norm_squared();
        m.2 += 1;
        if solid.get(i) == Some(&true) {
            solid_centres[layers.of(r.z)] += 1;
        }
    }
    // each centre's whole shell counts for its layer, so a bond within a layer
    // counts twice: a crystal layer then weighs its in-plane and its out-of-plane
    // bonds as the crystal does
    let mut order = vec![BondOrder::new(6); bins];
    for_each_bond(positions, boundary, cutoff, |bond, mid| {
        order[layers.of(mid.z - 0.5 * bond.z)].add(bond);
        order[layers.of(mid.z + 0.5 * bond.z)].add(bond);
    });
    (0..bins)
        .map(|k| {
            let (sum, squares, count) = moments[k];
            let n = count as f64;
            Layer {
                z: (k as f64 + 0.5) * h,
                solid_fraction: volume[k] / (area * h),
                vx: (count > 0).then(|| sum.x / n),
                temperature: (count > 1).then(|| ((squares / n - (sum / n).norm_squared()) / 3.0).max(0.0)),
                q6: order[k].value(),
                solid_like: (count > 0).then(|| solid_centres[k] as f64 / n),
                centres: count,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::walls::Couette;

    fn slab(lengths: [f64; 3]) -> Couette {
        Couette::new(lengths, 1.0, (0.0, Vec::new()), (0.0, Vec::new()))
    }

    #[test]
    fn slices_add_up_to_the_sphere() {
        let a = 0.7;
        // slices of 0.2 over [−1, 1.4] cover the sphere [−0.37, 1.03]
        let total: f64 = (0..12).map(|k| slice_volume(a, 0.33, -1.0 + 0.2 * k as f64, -0.8 + 0.2 * k as f64)).sum();
        assert!((total - 4.0 / 3.0 * std::f64::consts::PI * a.powi(3)).abs() < 1e-12);
    }

    #[test]
    fn profile_conserves_the_solid_volume() {
        // every sphere inside [0, 5]
        let pos: Vec<Vec3> = (0..50).map(|k| Vec3::new(0.0, 0.0, 0.55 + 0.08 * k as f64)).collect();
        let vel: Vec<Vec3> = pos.iter().map(|r| Vec3::new(r.z, 0.0, 0.0)).collect();
        let p = profile(&pos, &vel, &[], 1.0, 2.0, Layers { lz: 5.0, bins: 25 }, &slab([4.0, 4.0, 5.0]), 1.0);
        let h = 5.0 / 25.0;
        let solid: f64 = p.iter().map(|x| x.solid_fraction * 2.0 * h).sum();
        assert!((solid - 50.0 * std::f64::consts::PI / 6.0).abs() < 1e-9);
        // v_x = z of the centres: each layer's mean lies within it
        for layer in p.iter().filter(|x| x.z > 0.6 && x.z < 4.4) {
            let vx = layer.vx.expect("every layer in [0.6, 4.4] holds a centre");
            assert!((vx - layer.z).abs() <= 0.5 * h + 1e-12, "{layer:?}");
        }
    }

    /// The temperature of a layer is the spread about its own mean motion: a drift
    /// common to all its centres adds nothing.
    #[test]
    fn layer_temperature_is_the_spread_about_the_layer_mean() {
        let pos: Vec<Vec3> = (0..4).map(|i| Vec3::new(1.5 * i as f64, 0.0, 1.0)).collect();
        let drift = Vec3::new(5.0, 0.0, 0.0);
        let vel: Vec<Vec3> =
            [Vec3::x(), -Vec3::x(), 2.0 * Vec3::y(), -2.0 * Vec3::y()].iter().map(|v| v + drift).collect();
        let p = profile(&pos, &vel, &[], 1.0, 144.0, Layers { lz: 4.0, bins: 4 }, &slab([12.0, 12.0, 4.0]), 1.6);
        let layer = p[1];
        assert_eq!(layer.vx, Some(5.0));
        // Σ|c|²/n = (1 + 1 + 4 + 4)/4, a third of it per component
        assert!((layer.temperature.unwrap() - 2.5 / 3.0).abs() < 1e-12, "{layer:?}");
        assert_eq!(p[0].temperature, None);
    }

    /// A layer without centres has no mean velocity (not zero), and no bonds.
    #[test]
    fn empty_layers_have_no_velocity_and_no_order() {
        // two planes of centres at z = 1 and z = 3 in a gap of 4, ten layers
        let mut pos = Vec::new();
        for z in [1.0, 3.0] {
            for i in 0..4 {
                pos.push(Vec3::new(1.5 * i as f64, 0.0, z));
            }
        }
        let vel = vec![Vec3::new(0.5, 0.0, 0.0); pos.len()];
        // bonds of 1.5 within each plane, none across the planes' distance of 2
        let p = profile(&pos, &vel, &[], 1.0, 144.0, Layers { lz: 4.0, bins: 10 }, &slab([12.0, 12.0, 4.0]), 1.6);
        for layer in &p {
            let holds_centres = (layer.z - 1.0).abs() < 0.2 || (layer.z - 3.0).abs() < 0.2;
            assert_eq!(layer.vx.is_some(), holds_centres, "{layer:?}");
            assert_eq!(layer.q6.is_some(), holds_centres, "{layer:?}");
            if holds_centres {
                assert_eq!(layer.vx, Some(0.5));
                // every centre moves alike: no spread about the mean
                assert!(layer.temperature.unwrap().abs() < 1e-15);
            }
        }
    }

    /// Each layer of an fcc crystal holds its centres' full shells: Q6 of the
    /// cuboctahedron, 0.57452, in every layer with centres.
    #[test]
    fn layers_of_an_fcc_crystal_have_the_fcc_order() {
        let (l, sigma) = (0.0786, 0.004);
        let sites = crate::scene::fcc_slab(l, sigma, 0.01, 0.04).sites;
        let vel = vec![Vec3::zeros(); sites.len()];
        let (bins, lz) = (50, 0.05);
        let p = profile(&sites, &vel, &[], sigma, l * l, Layers { lz, bins }, &slab([l, l, lz]), 1.2 * sigma);
        let inner: Vec<&Layer> = p.iter().filter(|x| x.vx.is_some() && x.z > 0.014 && x.z < 0.036).collect();
        assert!(inner.len() >= 5, "{} inner layers with centres", inner.len());
        for layer in inner {
            // the slab is stretched by l/(19 σ) in the plane and not across it: its
            // shell is a slightly flattened cuboctahedron
            let q6 = layer.q6.unwrap();
            assert!((q6 - 0.5745).abs() < 0.01, "{layer:?}");
        }
    }
}
