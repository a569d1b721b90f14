//! The body force: none, or gravity along −z. A type parameter, so that a scene
//! without gravity compiles without any of its terms.

use crate::physics::Vec3;

pub trait Field: Copy {
    const PRESENT: bool;
    /// Acceleration along −z, m/s².
    fn g(&self) -> f64;

    /// Position and velocity after `dt` of free flight from (r, v).
    #[inline]
    fn fly(&self, r: &Vec3, v: &Vec3, dt: f64) -> (Vec3, Vec3) {
        if Self::PRESENT {
            let g = self.g();
            (r + v * dt - Vec3::new(0.0, 0.0, 0.5 * g * dt * dt), v - Vec3::new(0.0, 0.0, g * dt))
        } else {
            (r + v * dt, *v)
        }
    }

    /// Earliest t ≥ 0 at which the height z(t) = z + vz t − g t²/2 reaches `level`
    /// (from below if `up`, from above otherwise), or infinity.
    #[inline]
    fn time_to_level(&self, z: f64, vz: f64, level: f64, up: bool) -> f64 {
        level_time(z, vz, if Self::PRESENT { self.g() } else { 0.0 }, level, up)
    }
}

/// Earliest t ≥ 0 at which z(t) = z + vz t − g t²/2 reaches `level` (from below if
/// `up`, from above otherwise), or infinity: for a field's `time_to_level`, and for
/// a plate plane, with vz relative to the plate.
#[inline]
pub fn level_time(z: f64, vz: f64, g: f64, level: f64, up: bool) -> f64 {
    let gap = level - z;
    if g == 0.0 {
        let t = gap / vz;
        return if (up && vz > 0.0) || (!up && vz < 0.0) { t.max(0.0) } else { f64::INFINITY };
    }
    // (g/2) t² − vz t + gap = 0
    let disc = vz * vz - 2.0 * g * gap;
    if up {
        // beyond the level already: now, unless exactly on it and moving away
        if gap < 0.0 || (gap == 0.0 && vz > 0.0) {
            return 0.0;
        }
        if gap == 0.0 {
            return f64::INFINITY;
        }
        if vz <= 0.0 || disc < 0.0 {
            return f64::INFINITY;
        }
        // smaller root, cancellation-free: t = 2 gap / (vz + sqrt(disc))
        2.0 * gap / (vz + disc.sqrt())
    } else {
        // below the level already: now; exactly on it and moving up (a particle
        // that has just crossed it upward): when it falls back
        if gap > 0.0 || (gap == 0.0 && vz <= 0.0) {
            return 0.0;
        }
        if gap == 0.0 {
            return 2.0 * vz / g;
        }
        // gap < 0: one positive root, t = (vz + sqrt(disc)) / g written without cancellation
        let s = disc.sqrt();
        if vz >= 0.0 {
            (vz + s) / g
        } else {
            -2.0 * gap / (s - vz)
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NoGravity;

impl Field for NoGravity {
    const PRESENT: bool = false;
    #[inline]
    fn g(&self) -> f64 {
        0.0
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gravity(pub f64);

impl Field for Gravity {
    const PRESENT: bool = true;
    #[inline]
    fn g(&self) -> f64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_times_under_gravity() {
        let g = Gravity(9.81);
        // thrown up at 1 m/s from 0: reaches 0.05 m at the smaller root of 4.905 t² − t + 0.05
        let t = g.time_to_level(0.0, 1.0, 0.05, true);
        let expect = (1.0 - (1.0f64 - 4.0 * 4.905 * 0.05).sqrt()) / (2.0 * 4.905);
        assert!((t - expect).abs() < 1e-15);
        // never reaches 1 m
        assert_eq!(g.time_to_level(0.0, 1.0, 1.0, true), f64::INFINITY);
        // falls to −0.1 m from rest
        let t = g.time_to_level(0.0, 0.0, -0.1, false);
        assert!((t - (0.2f64 / 9.81).sqrt()).abs() < 1e-15);
        // thrown up, comes back down past the start
        let t = g.time_to_level(0.0, 1.0, -0.1, false);
        let z = 1.0 * t - 0.5 * 9.81 * t * t;
        assert!((z + 0.1).abs() < 1e-15);
        assert_eq!(NoGravity.time_to_level(0.0, 2.0, 1.0, true), 0.5);
        assert_eq!(NoGravity.time_to_level(0.0, 2.0, -1.0, false), f64::INFINITY);
    }
}
