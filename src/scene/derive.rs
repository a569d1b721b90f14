//! The sizes and constants of a scene, derived from its spec without building it,
//! and the checks that need them (the box, the gap, the load, the crystal slab):
//! every one that fails is reported, beside the spec's own field errors.

use serde::Serialize;

use super::lattice::fcc_slab;
use crate::engine::boundary::{Boundary, LeesEdwards, Periodic};
use crate::engine::lists::Centre;
use crate::engine::walls::Couette;
use crate::engine::Lists;
use crate::physics::kinetic::{enskog_rate, sphere_volume};
use crate::physics::restitution::Restitution;
use crate::spec::{
    Capacity, Drive, FieldError, InitialSpec, JobSpec, RestitutionSpec, SceneKind, SearchSpec,
    MAX_RANDOM_SOLID_FRACTION_WITH_WALLS,
};

/// What `granflow validate` prints and `summary.json` keeps under `scene`.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Derived {
    pub kind: SceneKind,
    pub particles: u64,
    /// m
    pub lx: f64,
    pub ly: f64,
    pub lz: f64,
    /// m/s: the speed of the image box above (Lees–Edwards), 0 for a box
    pub plate_speed: f64,
    /// m
    pub diameter: f64,
    /// kg
    pub particle_mass: f64,
    pub solid_fraction: f64,
    /// 1/m³
    pub number_density: f64,
    /// initial T_tr = m × velocity variance, J
    pub temperature: f64,
    /// Enskog collision rate per particle at the initial temperature, 1/s
    pub enskog_collision_rate: f64,
    /// V0 of the velocity-dependent restitution after defaults, m/s
    pub restitution_v0: Option<f64>,
    /// shear rate used for t* = tγ/2, 1/s (0 for a box)
    pub shear_rate: f64,
    /// couette: hemispheres per plate, the spacing of their square array and the
    /// closest pair of them on either plate (never under σ), m
    pub wall_spheres: Option<usize>,
    pub wall_spacing: Option<f64>,
    pub wall_min_distance: Option<f64>,
    /// couette: the paper's two fractions ("a nominal solid volume fraction of 0.6
    /// with the density of the interior particles … 0.568"), read as the particles'
    /// volume over the room between the plates less the hemispheres' halves in it
    /// (interior), and over the room between the hemispheres' tips (nominal)
    pub interior_solid_fraction: Option<f64>,
    pub nominal_solid_fraction: Option<f64>,
}

impl Derived {
    /// The restitution law with coefficient `e0`: velocity-dependent exactly where
    /// derive resolved its V0.
    pub fn restitution(&self, e0: f64) -> Restitution {
        match self.restitution_v0 {
            Some(v0) => Restitution::VelocityDependent { e0, v0 },
            None => Restitution::Constant { e0 },
        }
    }
}

/// Largest load a Couette run takes, as P* = (W/A)/(ρ σ² γ²): far beyond it the plate
/// drives the particles so fast that contact times lose their precision and the
/// run ends in overlaps (measured at P* = 7e15 and 4e17).
pub const MAX_LOAD_P_STAR: f64 = 1e7;

/// Sizes and constants of the scene, without building it: the spec's field errors,
/// or else every geometric check that fails.
pub fn derive(spec: &JobSpec, capacity: Capacity) -> Result<Derived, Vec<FieldError>> {
    spec.validate(capacity)?;
    let s = &spec.scene;
    let n = s.particles as f64;
    let sigma = s.diameter;
    let couette = s.kind == SceneKind::Couette;
    let volume = n * sphere_volume(sigma) / s.solid_fraction;
    // couette: Lx = Ly from the interior volume over the gap; else a cube
    let (l, lz) = if couette { ((volume / s.gap).sqrt(), s.gap) } else { (volume.cbrt(), volume.cbrt()) };
    let mut errors = box_errors(spec, l, lz);
    if couette {
        errors.extend(plate_errors(spec, l));
    }
    if let (true, Some(load)) = (couette, &s.load) {
        let p_star_force = l * l * s.density * sigma * sigma * s.shear_rate.powi(2);
        if load.force > MAX_LOAD_P_STAR * p_star_force {
            errors.push(FieldError {
                path: "scene.load.force".into(),
                value: load.force.into(),
                allowed: format!(
                    "(0, {:.4e}] N for this cell: W/A at most P* = {MAX_LOAD_P_STAR:e} ρσ²γ² (fig. 12's 400 N is \
                     P* ≈ 1e5, where the bed is already pressed into contact)",
                    MAX_LOAD_P_STAR * p_star_force
                ),
            });
        }
    }
    if let InitialSpec::Layered { solid_z_star } = &s.initial {
        errors.extend(slab_errors(spec, *solid_z_star, l, lz));
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    let mass = s.density * sphere_volume(sigma);
    let shear_rate = if s.kind == SceneKind::Box { 0.0 } else { s.shear_rate };
    // couette: γ = 2U/Lz (both plates at ±U) or U/Lz (top only)
    let plate_speed = match (s.kind, s.drive) {
        (SceneKind::Couette, Drive::Both) => 0.5 * shear_rate * lz,
        (SceneKind::Couette, Drive::Top) => shear_rate * lz,
        _ => shear_rate * l,
    };
    let temperature = mass * s.temperature;
    let number_density = n / volume;
    let restitution_v0 = match spec.material.restitution {
        RestitutionSpec::VelocityDependent { v0, .. } => {
            let scale = if couette { 2.0 * plate_speed } else { plate_speed };
            Some(v0.unwrap_or(default_v0(scale, s.temperature)))
        }
        RestitutionSpec::Constant { .. } => None,
    };
    Ok(Derived {
        kind: s.kind,
        particles: s.particles,
        lx: l,
        ly: l,
        lz,
        plate_speed,
        diameter: sigma,
        particle_mass: mass,
        solid_fraction: s.solid_fraction,
        number_density,
        temperature,
        enskog_collision_rate: enskog_rate(number_density, sigma, s.solid_fraction, temperature, mass),
        restitution_v0,
        shear_rate,
        wall_spheres: couette.then(|| (s.wall_spheres_per_side() as usize).pow(2)),
        wall_spacing: couette.then(|| l / s.wall_spheres_per_side() as f64),
        wall_min_distance: None,
        interior_solid_fraction: couette.then(|| {
            n * sphere_volume(sigma) / (l * l * lz - (s.wall_spheres_per_side() as f64).powi(2) * sphere_volume(sigma))
        }),
        nominal_solid_fraction: couette.then(|| n * sphere_volume(sigma) / (l * l * (lz - sigma))),
    })
}

/// The neighbour lists' shell width s in σ for `spec`: its `run.shell`, or the
/// fastest measured at its solid fraction.
pub(super) fn list_shell(spec: &JobSpec) -> f64 {
    spec.run.shell.unwrap_or_else(|| Lists::tuned(spec.scene.solid_fraction).shell)
}

/// The box must hold the engine's least cells per axis (with 1 % to spare for the
/// packing's inflated spheres): a smaller box could miss collisions. The cells are σ
/// wide, or (1 + s)σ when the spec asks for neighbour lists.
fn box_errors(spec: &JobSpec, l: f64, lz: f64) -> Vec<FieldError> {
    let s = &spec.scene;
    let sigma = s.diameter;
    let width = if spec.run.search == SearchSpec::Lists { (1.0 + list_shell(spec)) * sigma } else { sigma };
    let couette = s.kind == SceneKind::Couette;
    let cells = match s.kind {
        SceneKind::Box => Periodic::MIN_CELLS,
        SceneKind::LeesEdwards => LeesEdwards::MIN_CELLS,
        SceneKind::Couette => Couette::MIN_CELLS,
    };
    let least = |cells: usize| 1.01 * cells as f64 * width;
    let mut errors = Vec::new();
    let radius = 0.5 * list_shell(spec) * sigma;
    if spec.run.search == SearchSpec::Lists && !Centre::holds([l, l, lz], radius) {
        // the least radius is 100 times the rounding of the largest coordinate
        let least_shell = 2.0 * 100.0 * (l.max(lz) + radius) * f32::EPSILON as f64 / sigma;
        errors.push(FieldError {
            path: "run.shell".into(),
            value: list_shell(spec).into(),
            allowed: format!(
                "at least {least_shell:.3} for a box {:.0} diameters wide (shell centres are single precision)",
                l.max(lz) / sigma
            ),
        });
    }
    if couette && lz < least(cells[2]) {
        errors.push(FieldError {
            path: "scene.gap".into(),
            value: s.gap.into(),
            allowed: format!("at least {} ({} diameters)", least(cells[2]), cells[2]),
        });
    }
    let lateral = least(cells[0].max(cells[1]).max(if couette { 0 } else { cells[2] }));
    if l < lateral {
        let box_volume = if couette { lateral * lateral * s.gap } else { lateral.powi(3) };
        let needed = (box_volume * s.solid_fraction / sphere_volume(sigma)).ceil() as u64;
        let across = lateral / sigma;
        errors.push(FieldError {
            path: "scene.particles".into(),
            value: s.particles.into(),
            allowed: format!(
                "at least {needed} at solid fraction {} (the box must be {across:.2} diameters wide)",
                s.solid_fraction
            ),
        });
    }
    errors
}

/// The hemispheres of a plate may not overlap (the paper's rule), so their square
/// array needs a spacing Lx/n_w of at least σ; and no sphere may pass between
/// them, so the spacing must stay under √2 σ (the hole at the middle of four is
/// s/√2 from them). Both fields that set the spacing are named.
fn plate_errors(spec: &JobSpec, l: f64) -> Vec<FieldError> {
    let s = &spec.scene;
    let (sigma, per_side) = (s.diameter, s.wall_spheres_per_side() as f64);
    if l >= per_side * sigma * 2f64.sqrt() {
        let least = (l / (sigma * 2f64.sqrt())).floor() + 1.0;
        return vec![FieldError {
            path: "scene.wall_spheres_per_side".into(),
            value: s.wall_spheres_per_side().into(),
            allowed: format!(
                "at least {least}: the plates are {:.2} mm wide, and with {per_side} hemispheres along a side of σ = {} mm a sphere would pass between them (their spacing must stay under √2 σ)",
                1e3 * l,
                1e3 * sigma
            ),
        }];
    }
    if l >= per_side * sigma {
        return Vec::new();
    }
    let least = per_side * sigma;
    let densest = s.particles as f64 * sphere_volume(sigma) / (least * least * s.gap);
    let why = format!(
        "the plates are {:.2} mm wide, and {per_side} hemispheres of σ = {} mm along a side need {:.2} mm: no pair of them may overlap",
        1e3 * l,
        1e3 * sigma,
        1e3 * least
    );
    vec![
        FieldError {
            path: "scene.solid_fraction".into(),
            value: s.solid_fraction.into(),
            allowed: format!("at most {:.4} ({why})", densest * (1.0 - 1e-9)),
        },
        FieldError {
            path: "scene.wall_spheres_per_side".into(),
            value: s.wall_spheres_per_side().into(),
            allowed: format!("at most {} ({why})", (l / sigma).floor()),
        },
    ]
}

/// A layered start's crystal must sit a diameter clear of the plates, hold no more
/// sites than there are particles, and leave room for the rest as a random fluid.
fn slab_errors(spec: &JobSpec, solid_z_star: [f64; 2], l: f64, lz: f64) -> Vec<FieldError> {
    let s = &spec.scene;
    let sigma = s.diameter;
    let z = solid_z_star.map(|zs| zs * l + 0.5 * lz);
    let (lo, hi) = (1.01 * sigma, lz - 1.01 * sigma);
    let allowed = |what: String| FieldError {
        path: "scene.initial.solid_z_star".into(),
        value: serde_json::json!(solid_z_star),
        allowed: what,
    };
    if z[0] < lo || z[1] > hi {
        return vec![allowed(format!(
            "a range within [{:.4}, {:.4}] (a diameter clear of the plates)",
            (lo - 0.5 * lz) / l,
            (hi - 0.5 * lz) / l
        ))];
    }
    let slab = fcc_slab(l, sigma, z[0], z[1]);
    let sites = slab.sites.len() as u64;
    if sites > s.particles {
        return vec![allowed(format!(
            "a thinner slab: it holds {sites} sites, more than the {} particles",
            s.particles
        ))];
    }
    // the fluid and the hemispheres beside it (half of each in the gap) must fit
    // at random in the regions beside the crystal that can hold a sphere
    let sphere = sphere_volume(sigma);
    let regions = slab.fluid_regions(lz, sigma);
    let hemispheres = regions.len() as f64 * 0.5 * (s.wall_spheres_per_side() as f64).powi(2) * sphere;
    let room = l * l * regions.iter().map(|r| r.height).sum::<f64>();
    let fluid = ((s.particles - sites) as f64 * sphere + hemispheres) / room;
    if fluid <= MAX_RANDOM_SOLID_FRACTION_WITH_WALLS {
        return Vec::new();
    }
    let heights: Vec<String> = regions.iter().map(|r| format!("{:.1} mm", 1e3 * r.height)).collect();
    vec![FieldError {
        path: "scene.solid_fraction".into(),
        value: s.solid_fraction.into(),
        allowed: format!(
            "less: beside the crystal ({sites} sites, {:.1} mm of the gap) the {} other spheres and the hemispheres would fill {fluid:.3} of the {} of gap that can hold them (a random fluid fills at most {MAX_RANDOM_SOLID_FRACTION_WITH_WALLS})",
            1e3 * (slab.top() - slab.bottom() + slab.spacing),
            s.particles - sites,
            if heights.is_empty() { "none".to_string() } else { heights.join(" + ") }
        ),
    }]
}

/// V0 of eq. 2 when the spec leaves it out: half the sliding speed of a sheared
/// scene (the analogue of the couette wall speed U), else the thermal speed.
fn default_v0(plate_speed: f64, variance: f64) -> f64 {
    if plate_speed > 0.0 {
        0.5 * plate_speed
    } else {
        variance.sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::lattice::fcc_slab;

    /// An fcc slab in 0.01 ≤ Z* ≤ 0.2: nothing fits between the crystal and the top
    /// hemispheres, so all fluid must go below it, where in a cell 5 % denser than
    /// the paper's (φ = 0.568 over the gap, 19 × 19 hemispheres) it would be denser
    /// than a random packing (0.660 of the room by volume); in the paper's cell it
    /// fits.
    #[test]
    fn a_layered_start_is_refused_where_its_fluid_cannot_be_random() {
        let spec = |scene: &str| {
            JobSpec::from_json(&format!(
                r#"{{"scene": {{"kind": "couette"{scene},
                    "initial": {{"kind": "layered", "solid_z_star": [0.01, 0.2]}}}}}}"#
            ))
            .unwrap()
        };
        let errors = derive(&spec(r#", "solid_fraction": 0.568, "wall_spheres_per_side": 19"#), Capacity::default())
            .unwrap_err();
        assert_eq!(errors.len(), 1);
        assert_eq!(errors[0].path, "scene.solid_fraction");
        assert!(errors[0].allowed.contains("fill 0.660 of the 19.6 mm"), "{}", errors[0].allowed);
        let d = derive(&spec(""), Capacity::default()).unwrap();
        let z = [0.01, 0.2].map(|zs| zs * d.lx + 0.5 * d.lz);
        let slab = fcc_slab(d.lx, d.diameter, z[0], z[1]);
        let regions = slab.fluid_regions(d.lz, d.diameter);
        assert_eq!(regions.len(), 1, "{regions:?}");
        assert!(regions[0].centres.1 < slab.bottom());
    }

    /// The default cell is the paper's: Lx = 80.68 mm (20 hemispheres of 4 mm fit
    /// along a side), its interior fraction 0.568 and its nominal 0.598 ("0.6") by
    /// the definitions of `Derived`. The old cell, 0.568 over the whole gap, makes
    /// plates of 78.62 mm on which 20 hemispheres would overlap: refused, naming both
    /// fields that set the spacing, with the largest values that keep it.
    #[test]
    fn the_default_cell_is_the_papers_and_its_plates_never_overlap() {
        let couette =
            |scene: &str| JobSpec::from_json(&format!(r#"{{"scene": {{"kind": "couette"{scene}}}}}"#)).unwrap();
        let d = derive(&couette(""), Capacity::default()).unwrap();
        assert!((d.lx - 0.08068).abs() < 1e-5, "{}", d.lx);
        assert!((d.interior_solid_fraction.unwrap() - 0.568).abs() < 1e-4, "{d:?}");
        assert!((d.nominal_solid_fraction.unwrap() - 0.5978).abs() < 1e-4, "{d:?}");
        assert!(d.wall_spacing.unwrap() >= d.diameter);
        let errors = derive(&couette(r#", "solid_fraction": 0.568, "wall_spheres_per_side": 20"#), Capacity::default())
            .unwrap_err();
        let paths: Vec<&str> = errors.iter().map(|e| e.path.as_str()).collect();
        assert_eq!(paths, ["scene.solid_fraction", "scene.wall_spheres_per_side"], "{errors:?}");
        assert!(errors[0].allowed.starts_with("at most 0.5486 ("), "{}", errors[0].allowed);
        assert!(errors[1].allowed.starts_with("at most 19 ("), "{}", errors[1].allowed);
        // the largest fraction named is taken, and by default the plates hold as
        // many hemispheres as fit (19 in the denser cell)
        assert!(derive(&couette(r#", "solid_fraction": 0.5486"#), Capacity::default()).is_ok());
        assert_eq!(
            derive(&couette(r#", "solid_fraction": 0.568"#), Capacity::default()).unwrap().wall_spheres,
            Some(361)
        );
        assert!(
            derive(&couette(r#", "solid_fraction": 0.568, "wall_spheres_per_side": 19"#), Capacity::default()).is_ok()
        );
    }

    /// The geometric checks are reported together: a gap too thin and a plate too
    /// narrow in one spec name both fields.
    #[test]
    fn every_geometric_error_is_named_at_once() {
        let spec = JobSpec::from_json(
            r#"{"scene": {"kind": "couette", "particles": 3, "gap": 0.005, "solid_fraction": 0.3, "wall_spheres_per_side": 1}}"#,
        )
        .unwrap();
        let errors = derive(&spec, Capacity::default()).unwrap_err();
        let paths: Vec<&str> = errors.iter().map(|e| e.path.as_str()).collect();
        assert_eq!(paths, ["scene.gap", "scene.particles", "scene.wall_spheres_per_side"], "{errors:?}");
    }
}
