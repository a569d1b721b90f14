//! Profiles across the gap: solid fraction (exact volume of each sphere inside each
//! layer) and mean streamwise velocity of the centres in each layer.

use crate::physics::Vec3;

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

/// (layer centre z, solid fraction, mean v_x) for `bins` layers over [0, lz].
pub fn profile(
    positions: &[Vec3],
    velocities: &[Vec3],
    sigma: f64,
    area: f64,
    lz: f64,
    bins: usize,
) -> Vec<(f64, f64, f64)> {
    let h = lz / bins as f64;
    let a = 0.5 * sigma;
    let mut volume = vec![0.0; bins];
    let mut vx = vec![(0.0, 0usize); bins];
    for (r, v) in positions.iter().zip(velocities) {
        let first = (((r.z - a) / h).floor().max(0.0) as usize).min(bins - 1);
        let last = (((r.z + a) / h).floor().max(0.0) as usize).min(bins - 1);
        for (k, vol) in volume.iter_mut().enumerate().take(last + 1).skip(first) {
            *vol += slice_volume(a, r.z, k as f64 * h, (k + 1) as f64 * h);
        }
        let k = ((r.z / h).floor().max(0.0) as usize).min(bins - 1);
        vx[k].0 += v.x;
        vx[k].1 += 1;
    }
    (0..bins)
        .map(|k| {
            let (sum, count) = vx[k];
            ((k as f64 + 0.5) * h, volume[k] / (area * h), if count > 0 { sum / count as f64 } else { 0.0 })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let p = profile(&pos, &vel, 1.0, 2.0, 5.0, 25);
        let h = 5.0 / 25.0;
        let solid: f64 = p.iter().map(|x| x.1 * 2.0 * h).sum();
        assert!((solid - 50.0 * std::f64::consts::PI / 6.0).abs() < 1e-9);
        // v_x = z of the centres: each layer's mean lies within it
        for (z, _, vx) in p.iter().filter(|x| x.2 != 0.0) {
            assert!((vx - z).abs() <= 0.5 * h + 1e-12);
        }
    }
}
