//! Steinhardt bond-orientational order over bonds (Steinhardt, Nelson & Ronchetti,
//! PRB 28, 784 (1983); paper eqs. 11–12): Q_lm = mean over bonds of Y_lm(bond
//! direction), Q_l = sqrt(4π/(2l+1) Σ_m |Q_lm|²). Random bonds give E[Q_l²] = 1/N_b.

use crate::engine::boundary::{Boundary, MAX_NEIGHBOUR_CELLS};
use crate::engine::cells::CellGrid;
use crate::physics::Vec3;

/// Running sums of Y_lm over bonds, m = 0..=l (Y_{l,−m} = (−1)^m conj(Y_lm) adds nothing new).
#[derive(Clone, Debug)]
pub struct BondOrder {
    l: usize,
    /// Σ Re Y_lm and Σ Im Y_lm
    sums: Vec<(f64, f64)>,
    bonds: u64,
    /// scratch for the associated Legendre functions
    legendre: Vec<f64>,
    norms: Vec<f64>,
}

impl BondOrder {
    pub fn new(l: usize) -> Self {
        // N_lm = sqrt((2l+1)/(4π) (l−m)!/(l+m)!)
        let norms = (0..=l)
            .map(|m| {
                let ratio: f64 = ((l - m + 1)..=(l + m)).map(|k| k as f64).product::<f64>().recip();
                ((2 * l + 1) as f64 / (4.0 * std::f64::consts::PI) * ratio).sqrt()
            })
            .collect();
        BondOrder { l, sums: vec![(0.0, 0.0); l + 1], bonds: 0, legendre: vec![0.0; l + 1], norms }
    }

    pub fn bonds(&self) -> u64 {
        self.bonds
    }

    /// Adds one bond (any length; only its direction counts).
    pub fn add(&mut self, bond: &Vec3) {
        let r = bond.norm();
        if r == 0.0 {
            return;
        }
        let (x, y, z) = (bond.x / r, bond.y / r, bond.z / r);
        self.associated_legendre(z);
        let rho = (x * x + y * y).sqrt();
        // e^{imφ} from the unit vector (cos φ, sin φ) by repeated multiplication
        let (c, s) = if rho > 0.0 { (x / rho, y / rho) } else { (1.0, 0.0) };
        let (mut re, mut im) = (1.0, 0.0);
        for m in 0..=self.l {
            let amplitude = self.norms[m] * self.legendre[m];
            self.sums[m].0 += amplitude * re;
            self.sums[m].1 += amplitude * im;
            (re, im) = (re * c - im * s, re * s + im * c);
        }
        self.bonds += 1;
    }

    /// P_l^m(x) for m = 0..=l into `self.legendre` (standard upward recurrences).
    fn associated_legendre(&mut self, x: f64) {
        let l = self.l;
        let sin_theta = (1.0 - x * x).max(0.0).sqrt();
        let mut p_mm = 1.0;
        for m in 0..=l {
            if m > 0 {
                p_mm *= -((2 * m - 1) as f64) * sin_theta;
            }
            if m == l {
                self.legendre[m] = p_mm;
                break;
            }
            let mut p_prev = p_mm;
            let mut p = x * (2 * m + 1) as f64 * p_mm;
            for k in (m + 2)..=l {
                let next = ((2 * k - 1) as f64 * x * p - (k + m - 1) as f64 * p_prev) / (k - m) as f64;
                p_prev = p;
                p = next;
            }
            self.legendre[m] = p;
        }
    }

    /// Q_l, or None without bonds.
    pub fn value(&self) -> Option<f64> {
        if self.bonds == 0 {
            return None;
        }
        let n = self.bonds as f64;
        let power: f64 = self
            .sums
            .iter()
            .enumerate()
            .map(|(m, (re, im))| (if m == 0 { 1.0 } else { 2.0 }) * (re * re + im * im) / (n * n))
            .sum();
        Some((4.0 * std::f64::consts::PI / (2 * self.l + 1) as f64 * power).sqrt())
    }

    /// The sums as a real vector of unit length whose dot product with another's is
    /// Σ_m q_lm q*_lm' / (|q_l| |q_l'|) over m = −l..l (m and −m together, as
    /// Y_{l,−m} = (−1)^m conj(Y_lm)); none without bonds.
    pub fn unit_vector(&self) -> Option<Vec<f64>> {
        let mut v: Vec<f64> = Vec::with_capacity(2 * self.sums.len());
        for (m, (re, im)) in self.sums.iter().enumerate() {
            let w = if m == 0 { 1.0 } else { 2f64.sqrt() };
            v.extend([w * re, w * im]);
        }
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        (self.bonds > 0 && norm > 0.0).then(|| v.iter().map(|x| x / norm).collect())
    }

    /// The random-bond reference 1/sqrt(N_b) (paper eq. 15).
    pub fn random_reference(&self) -> Option<f64> {
        (self.bonds > 0).then(|| (self.bonds as f64).powf(-0.5))
    }
}

/// Visits each pair (i < j) of `positions` closer than `cutoff` once, with its bond
/// vector from i to j (nearest image).
pub fn for_each_pair(
    positions: &[Vec3],
    boundary: &impl Boundary,
    cutoff: f64,
    mut visit: impl FnMut(usize, usize, &Vec3),
) {
    let mut grid = CellGrid::new(boundary.lengths(), cutoff, positions.len());
    let cells: Vec<usize> = positions.iter().map(|p| grid.cell_of(p)).collect();
    for (i, &c) in cells.iter().enumerate() {
        grid.insert(i, c);
    }
    let mut neighbours = [0u32; MAX_NEIGHBOUR_CELLS];
    let cutoff2 = cutoff * cutoff;
    for (i, a) in positions.iter().enumerate() {
        let count = boundary.neighbour_cells(&grid, cells[i], 0, &mut neighbours);
        for &c in &neighbours[..count] {
            for j in grid.members(c as usize).filter(|&j| j > i) {
                let mut d = positions[j] - a;
                boundary.nearest_image(&mut d, &mut Vec3::zeros(), 0.0);
                if d.norm_squared() < cutoff2 {
                    visit(i, j, &d);
                }
            }
        }
    }
}

/// Visits each pair of `positions` closer than `cutoff` once, with its bond
/// vector (nearest image) and midpoint.
pub fn for_each_bond(positions: &[Vec3], boundary: &impl Boundary, cutoff: f64, mut visit: impl FnMut(&Vec3, &Vec3)) {
    for_each_pair(positions, boundary, cutoff, |i, _, d| visit(d, &(positions[i] + 0.5 * d)));
}

/// Q6 of the bonds closer than `cutoff` whose midpoints' heights `in_slab` takes:
/// the bond order of a slab of the gap.
pub fn slab_bond_order(
    positions: &[Vec3],
    boundary: &impl Boundary,
    cutoff: f64,
    in_slab: impl Fn(f64) -> bool,
) -> BondOrder {
    let mut q = BondOrder::new(6);
    for_each_bond(positions, boundary, cutoff, |bond, mid| {
        if in_slab(mid.z) {
            q.add(bond);
        }
    });
    q
}

/// A particle's own bond order: Steinhardt q4 and q6 over its bonds (fcc: 0.191 and
/// 0.575, hcp: 0.097 and 0.485).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalOrder {
    pub q4: f64,
    pub q6: f64,
    pub bonds: u32,
}

/// q4 and q6 of every particle over its bonds shorter than `cutoff` (0 without bonds).
pub fn local_order(positions: &[Vec3], boundary: &impl Boundary, cutoff: f64) -> Vec<LocalOrder> {
    let mut shells = vec![(BondOrder::new(4), BondOrder::new(6)); positions.len()];
    for_each_pair(positions, boundary, cutoff, |i, j, d| {
        for k in [i, j] {
            shells[k].0.add(d);
            shells[k].1.add(d);
        }
    });
    shells
        .iter()
        .map(|(q4, q6)| LocalOrder {
            q4: q4.value().unwrap_or(0.0),
            q6: q6.value().unwrap_or(0.0),
            bonds: q6.bonds() as u32,
        })
        .collect()
}

/// The ten Wolde–Frenkel rule for a solid-like particle (P. R. ten Wolde, M. J.
/// Ruiz-Montero and D. Frenkel, J. Chem. Phys. 104, 9932 (1996); with the hard-sphere
/// threshold of S. Auer and D. Frenkel, Nature 409, 1020 (2001)): two neighbours are
/// connected when their normalised q6 vectors have a dot product above `dot`, and a
/// particle with at least `connections` connected neighbours is solid-like. In a
/// crystal neighbours' shells are alike (fcc and hcp: every particle solid-like); in a
/// fluid they are not.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolidRule {
    pub dot: f64,
    pub connections: u32,
}

/// Which particles are solid-like under `rule`, their neighbours being the particles
/// closer than `cutoff`.
pub fn solid_like(positions: &[Vec3], boundary: &impl Boundary, cutoff: f64, rule: SolidRule) -> Vec<bool> {
    let mut shells = vec![BondOrder::new(6); positions.len()];
    // Y_6m(−d) = Y_6m(d): the bond's sign does not matter for l = 6
    for_each_pair(positions, boundary, cutoff, |i, j, d| {
        shells[i].add(d);
        shells[j].add(d);
    });
    let units: Vec<Option<Vec<f64>>> = shells.iter().map(BondOrder::unit_vector).collect();
    let mut connected = vec![0u32; positions.len()];
    for_each_pair(positions, boundary, cutoff, |i, j, _| {
        if let (Some(a), Some(b)) = (&units[i], &units[j]) {
            if a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>() > rule.dot {
                connected[i] += 1;
                connected[j] += 1;
            }
        }
    });
    connected.iter().map(|&c| c >= rule.connections).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::boundary::Periodic;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn order(l: usize, bonds: &[Vec3]) -> f64 {
        let mut q = BondOrder::new(l);
        bonds.iter().for_each(|b| q.add(b));
        q.value().unwrap()
    }

    fn fcc_shell() -> Vec<Vec3> {
        let mut v = Vec::new();
        for (a, b) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            v.extend([Vec3::new(a, b, 0.0), Vec3::new(a, 0.0, b), Vec3::new(0.0, a, b)]);
        }
        v
    }

    #[test]
    fn reference_structures() {
        assert!((order(6, &fcc_shell()) - 0.57452).abs() < 5e-5);
        assert!((order(4, &fcc_shell()) - 0.19094).abs() < 5e-5);
        let sc = [Vec3::x(), -Vec3::x(), Vec3::y(), -Vec3::y(), Vec3::z(), -Vec3::z()];
        assert!((order(6, &sc) - 0.35355).abs() < 5e-5);
        let g = (1.0 + 5f64.sqrt()) / 2.0;
        let mut ico = Vec::new();
        for (a, b) in [(1.0, g), (1.0, -g), (-1.0, g), (-1.0, -g)] {
            ico.extend([Vec3::new(0.0, a, b), Vec3::new(a, b, 0.0), Vec3::new(b, 0.0, a)]);
        }
        assert!((order(6, &ico) - 0.66332).abs() < 5e-5);
    }

    /// Independent check through the addition theorem: Q_l² = (1/N²) Σ_ab P_l(â·b̂).
    #[test]
    fn matches_the_addition_theorem_for_random_bonds() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let legendre6 = |x: f64| (231.0 * x.powi(6) - 315.0 * x.powi(4) + 105.0 * x * x - 5.0) / 16.0;
        for _ in 0..50 {
            let bonds: Vec<Vec3> = (0..40)
                .map(|_| Vec3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)))
                .collect();
            let units: Vec<Vec3> = bonds.iter().map(|b| b.normalize()).collect();
            let direct: f64 = units.iter().flat_map(|a| units.iter().map(move |b| legendre6(a.dot(b)))).sum::<f64>()
                / (units.len() * units.len()) as f64;
            assert!((order(6, &bonds).powi(2) - direct).abs() < 1e-12);
        }
    }

    /// E[Q6²] = 1/N_b for isotropic bonds; tolerance 4 standard errors.
    #[test]
    fn random_bonds_give_the_random_reference() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let n_b = 100;
        let q2: Vec<f64> = (0..2000)
            .map(|_| {
                let bonds: Vec<Vec3> = (0..n_b)
                    .map(|_| loop {
                        let v = Vec3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
                        if v.norm() <= 1.0 && v.norm() > 1e-6 {
                            break v;
                        }
                    })
                    .collect();
                order(6, &bonds).powi(2)
            })
            .collect();
        let mean = q2.iter().sum::<f64>() / q2.len() as f64;
        let se = (q2.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (q2.len() - 1) as f64 / q2.len() as f64).sqrt();
        assert!((mean - 1.0 / n_b as f64).abs() < 4.0 * se, "{mean} ± {se}");
    }

    /// 4×4×4 conventional cells of fcc, nearest-neighbour distance 1, and its box.
    fn fcc_crystal() -> (Vec<Vec3>, f64) {
        let a = 2f64.sqrt();
        let basis = [Vec3::zeros(), Vec3::new(0.5, 0.5, 0.0), Vec3::new(0.5, 0.0, 0.5), Vec3::new(0.0, 0.5, 0.5)];
        let mut pos = Vec::new();
        for i in 0..4 {
            for j in 0..4 {
                for k in 0..4 {
                    for b in &basis {
                        pos.push((Vec3::new(i as f64, j as f64, k as f64) + b) * a);
                    }
                }
            }
        }
        (pos, 4.0 * a)
    }

    /// hcp: ABAB stacking of close-packed layers, nearest-neighbour distance 1, and
    /// its box (three cells of the cutoff 1.2 or more per axis).
    fn hcp_crystal() -> (Vec<Vec3>, [f64; 3]) {
        let (nx, ny, nz) = (6, 6, 6);
        let (a, c) = (1.0, (8.0f64 / 3.0).sqrt());
        let mut pos = Vec::new();
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let shift = if k % 2 == 1 { Vec3::new(0.5, 0.5 / 3f64.sqrt(), 0.0) } else { Vec3::zeros() };
                    let row = Vec3::new(0.5 * (j % 2) as f64, 0.0, 0.0);
                    let base = Vec3::new(i as f64 * a, j as f64 * a * 0.75f64.sqrt(), k as f64 * 0.5 * c);
                    pos.push(base + row + shift);
                }
            }
        }
        (pos, [nx as f64 * a, ny as f64 * a * 0.75f64.sqrt(), nz as f64 * 0.5 * c])
    }

    #[test]
    fn bonds_of_a_periodic_fcc_crystal() {
        let (pos, l) = fcc_crystal();
        let mut q = BondOrder::new(6);
        for_each_bond(&pos, &Periodic::new([l; 3]), 1.2, |b, _| q.add(b));
        assert_eq!(q.bonds(), 256 * 6); // 12 neighbours each, every bond once
        assert!((q.value().unwrap() - 0.57452).abs() < 5e-5);
        // and every particle has the fcc shell
        for local in local_order(&pos, &Periodic::new([l; 3]), 1.2) {
            assert_eq!(local.bonds, 12);
            assert!((local.q4 - 0.19094).abs() < 5e-5 && (local.q6 - 0.57452).abs() < 5e-5, "{local:?}");
        }
    }

    /// hcp: ABAB stacking of close-packed layers gives the hcp shell (Q4 0.09722,
    /// Q6 0.48476) to every particle.
    #[test]
    fn local_order_of_an_hcp_crystal() {
        let (pos, lengths) = hcp_crystal();
        for local in local_order(&pos, &Periodic::new(lengths), 1.2) {
            assert_eq!(local.bonds, 12);
            assert!((local.q4 - 0.09722).abs() < 5e-4 && (local.q6 - 0.48476).abs() < 5e-4, "{local:?}");
        }
    }

    const RULE: SolidRule = SolidRule { dot: 0.9, connections: 7 };

    /// The dot product of two particles' unit q6 vectors is, by the addition
    /// theorem, Σ_ab P6(â·b̂) over their bonds a and b, normalised by the same sum of
    /// each with itself.
    #[test]
    fn the_q6_dot_product_obeys_the_addition_theorem() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let legendre6 = |x: f64| (231.0 * x.powi(6) - 315.0 * x.powi(4) + 105.0 * x * x - 5.0) / 16.0;
        let mut draw = |n: usize| -> Vec<Vec3> {
            (0..n)
                .map(|_| {
                    Vec3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)).normalize()
                })
                .collect()
        };
        let cross =
            |a: &[Vec3], b: &[Vec3]| a.iter().flat_map(|x| b.iter().map(move |y| legendre6(x.dot(y)))).sum::<f64>();
        for _ in 0..50 {
            let (a, b) = (draw(9), draw(12));
            let unit = |bonds: &[Vec3]| {
                let mut q = BondOrder::new(6);
                bonds.iter().for_each(|d| q.add(d));
                q.unit_vector().unwrap()
            };
            let dot: f64 = unit(&a).iter().zip(unit(&b)).map(|(x, y)| x * y).sum();
            let direct = cross(&a, &b) / (cross(&a, &a) * cross(&b, &b)).sqrt();
            assert!((dot - direct).abs() < 1e-12, "{dot} against {direct}");
        }
        assert_eq!(BondOrder::new(6).unit_vector(), None);
    }

    /// Under the default rule (q6·q6 > 0.9, 7 connections, neighbours closer than
    /// 1.2) fcc and hcp are solid-like throughout, also shaken by up to ±0.06 of the
    /// neighbour distance per component (at ±0.08 hcp keeps 94 %, at ±0.1 half: the
    /// rule is for the cold crystals of a sheared granular bed, T* ~ 10⁻³); a random
    /// packing at φ = 0.55 (soft spheres relaxed to no overlap: a glass) is not (none
    /// of 2000 when written). Hexagonal layers stacked 0.85 apart with random
    /// offsets are solid-like too (92 %, and all under the usual 0.7): the rule sees
    /// local order, not rigidity, which a profile of V*x shows.
    #[test]
    fn solid_like_particles_of_crystals_and_of_a_random_packing() {
        let share = |flags: &[bool]| flags.iter().filter(|&&f| f).count() as f64 / flags.len() as f64;
        let (fcc, l) = fcc_crystal();
        let (hcp, lengths) = hcp_crystal();
        assert_eq!(share(&solid_like(&fcc, &Periodic::new([l; 3]), 1.2, RULE)), 1.0);
        assert_eq!(share(&solid_like(&hcp, &Periodic::new(lengths), 1.2, RULE)), 1.0);
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let mut shake = |pos: &[Vec3]| -> Vec<Vec3> {
            pos.iter()
                .map(|r| {
                    r + Vec3::new(rng.gen_range(-0.06..0.06), rng.gen_range(-0.06..0.06), rng.gen_range(-0.06..0.06))
                })
                .collect()
        };
        let hot_fcc = share(&solid_like(&shake(&fcc), &Periodic::new([l; 3]), 1.2, RULE));
        let hot_hcp = share(&solid_like(&shake(&hcp), &Periodic::new(lengths), 1.2, RULE));
        assert!(hot_fcc == 1.0 && hot_hcp == 1.0, "shaken fcc {hot_fcc}, hcp {hot_hcp}");
        // sliding layers: each hexagonal layer at its own random offset
        let (nx, ny, nz) = (12, 12, 12);
        let row = 0.75f64.sqrt();
        let mut layers = Vec::new();
        for k in 0..nz {
            let offset = Vec3::new(rng.gen_range(0.0..1.0), rng.gen_range(0.0..1.0), 0.0);
            for j in 0..ny {
                for i in 0..nx {
                    let p = Vec3::new(i as f64 + 0.5 * (j % 2) as f64, j as f64 * row, k as f64 * 0.85) + offset;
                    layers.push(Vec3::new(p.x.rem_euclid(nx as f64), p.y.rem_euclid(ny as f64 * row), p.z));
                }
            }
        }
        let box_ = Periodic::new([nx as f64, ny as f64 * row, nz as f64 * 0.85]);
        let sliding = share(&solid_like(&layers, &box_, 1.2, RULE));
        assert!(sliding > 0.5, "sliding layers: {sliding}");
        let n = 2000;
        let side = (n as f64 * std::f64::consts::PI / 6.0 / 0.55).cbrt();
        let container = crate::scene::init::Container::Periodic([side; 3]);
        let glass = crate::scene::init::random_packing(n, container, 1.0, &mut rng, &mut || false).unwrap();
        let random = share(&solid_like(&glass, &Periodic::new([side; 3]), 1.2, RULE));
        assert!(random < 0.01, "random packing: {random} solid-like");
    }
}
