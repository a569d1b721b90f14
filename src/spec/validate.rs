//! Reading a spec and checking it: every bad field named with its path, value and
//! allowed range, one check per section of the spec.

use serde::{Deserialize, Serialize};

use super::{defaults, Drive, InitialSpec, JobSpec, RestitutionSpec, SceneKind, SearchSpec, Until};

/// Bounds on what one job writes, so that no spec can fill the memory or the disk:
/// stress bins, Q6 rows and profile snapshots of a sheared run, the rows of all its
/// profiles, and the samples of the energy series.
pub const MAX_STRESS_BINS: f64 = 5e5;
/// Q6 rows, and profile snapshots
pub const MAX_SNAPSHOTS: f64 = 1e5;
/// rows of all the profile snapshots together
pub const MAX_PROFILE_ROWS: f64 = 5e6;
/// layers of one profile
pub const MAX_PROFILE_BINS: u32 = 10_000;
/// The most sphere centres one streamed snapshot holds (about 25 bytes each).
pub const MAX_STREAMED_POSITIONS: u32 = 5_000;
/// samples of the energy and temperature series
pub const MAX_SAMPLES: f64 = 1e6;

/// One bad field: where, what it was, what it may be.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FieldError {
    /// the field, e.g. `scene.solid_fraction`
    pub path: String,
    /// the value it had
    pub value: serde_json::Value,
    /// the range or kind of value it may have
    pub allowed: String,
}

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} = {}: allowed {}", self.path, self.value, self.allowed)
    }
}

/// A spec that is not well-formed JSON of the spec's shape.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{path}: {message}")]
pub struct ParseError {
    /// the nearest field to where parsing stopped, or its line and column
    pub path: String,
    /// serde's message
    pub message: String,
}

impl JobSpec {
    /// Parses JSON text, naming the field path of the first problem.
    pub fn from_json(text: &str) -> Result<JobSpec, ParseError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let spec =
            serde_path_to_error::deserialize(&mut *de).map_err(|e| parse_error(&e.path().to_string(), e.inner()))?;
        // nothing may follow the spec
        de.end().map_err(|e| parse_error("", &e))?;
        Ok(spec)
    }
}

/// A parse error at the nearest field the parser had reached, or, where it had
/// reached none (the top level, or between fields), at its line and column.
fn parse_error(path: &str, inner: &serde_json::Error) -> ParseError {
    let known: Vec<&str> = path.split('.').take_while(|s| !s.is_empty() && *s != "?").collect();
    if !known.is_empty() {
        return ParseError { path: known.join("."), message: inner.to_string() };
    }
    // the position is the path: serde's message need not say it again
    let at = format!("line {} column {}", inner.line(), inner.column());
    let message = inner.to_string();
    let message = message.strip_suffix(&format!(" at {at}")).unwrap_or(&message).to_string();
    ParseError { path: at, message }
}

/// Limits of the installation, not of the physics (`serve --max-particles`,
/// `--max-job-seconds`).
#[derive(Clone, Copy, Debug)]
pub struct Capacity {
    /// the most particles a job may have
    pub max_particles: u64,
    /// the longest wall time a job may take: a spec may ask less, and one that names
    /// none gets this (none: no limit)
    pub max_job_seconds: Option<f64>,
}

impl Default for Capacity {
    fn default() -> Self {
        Capacity { max_particles: 2_000_000, max_job_seconds: None }
    }
}

/// The largest solid fraction a random start reaches (random close packing is 0.64).
pub const MAX_RANDOM_SOLID_FRACTION: f64 = 0.62;
/// The same for the couette gap, counting the hemispheres' volume in it (the
/// paper's cell: 0.5395 × (1 + 400/4296) = 0.589).
pub const MAX_RANDOM_SOLID_FRACTION_WITH_WALLS: f64 = 0.63;

struct Checker {
    errors: Vec<FieldError>,
}

/// `path` = `every` taken over a run of `length` must not make more than `most`
/// rows: the least `every` that it may be.
fn at_most(c: &mut Checker, path: &str, every: f64, length: Option<f64>, most: f64, what: &str) {
    if let Some(length) = length.filter(|l| l.is_finite() && every > 0.0 && l / every > most) {
        c.fail(
            path,
            every,
            format!("at least {:.3e}: a run of {length} would make more than {most:e} {what}", length / most),
        );
    }
}

impl Checker {
    fn fail(&mut self, path: &str, value: impl Serialize, allowed: impl Into<String>) {
        let value = serde_json::to_value(value).unwrap_or(serde_json::Value::Null);
        self.errors.push(FieldError { path: path.into(), value, allowed: allowed.into() });
    }

    /// lo < x ≤ hi (open at lo when `open_lo`), finite.
    fn range(&mut self, path: &str, x: f64, lo: f64, hi: f64, open_lo: bool) {
        let ok = x.is_finite() && if open_lo { x > lo } else { x >= lo } && x <= hi;
        if !ok {
            let bracket = if open_lo { "(" } else { "[" };
            // no upper bound but finiteness: say so, not 1.8e308 in full
            let allowed =
                if hi == f64::MAX { format!("{bracket}{lo}, ∞), finite") } else { format!("{bracket}{lo}, {hi}]") };
            self.fail(path, x, allowed);
        }
    }
}

impl JobSpec {
    /// The run's length in t*, where the spec fixes it.
    fn length_t_star(&self) -> Option<f64> {
        let gamma = self.scene.shear_rate;
        match self.run.until.unwrap_or(defaults::until(self.scene.sheared())) {
            Until::TStar(x) => Some(x),
            Until::T(t) if self.scene.kind != SceneKind::Box => Some(0.5 * t * gamma),
            _ => None,
        }
    }

    /// The observe fields: each in its range, and none that would make more rows than
    /// the bounds above over the run's length.
    fn check_observe(&self, c: &mut Checker) {
        let (s, o) = (&self.scene, &self.observe);
        let sheared = s.kind != SceneKind::Box;
        let t_star = self.length_t_star();
        c.range("observe.stress_bin_t_star", o.stress_bin_t_star, 0.0, 1e9, true);
        at_most(c, "observe.stress_bin_t_star", o.stress_bin_t_star, t_star, MAX_STRESS_BINS, "stress bins");
        c.range("observe.q6.every_t_star", o.q6.every_t_star, 0.0, 1e9, true);
        at_most(c, "observe.q6.every_t_star", o.q6.every_t_star, t_star, MAX_SNAPSHOTS, "Q6 rows");
        if o.q6.z_star.iter().any(|z| !z.is_finite()) || o.q6.z_star[0] >= o.q6.z_star[1] {
            c.fail("observe.q6.z_star", o.q6.z_star, "[low, high] with low < high");
        }
        // bonds are found through cells of the cutoff's size, three or more a side
        c.range("observe.q6.cutoff", o.q6.cutoff, 0.0, 2.0, true);
        c.range("observe.q6.solid_dot", o.q6.solid_dot, -1.0, 1.0, false);
        if o.q6.solid_connections == 0 || o.q6.solid_connections > 24 {
            c.fail("observe.q6.solid_connections", o.q6.solid_connections, "1 to 24");
        }
        c.range("observe.profiles.every_t_star", o.profiles.every_t_star, 0.0, 1e9, true);
        at_most(c, "observe.profiles.every_t_star", o.profiles.every_t_star, t_star, MAX_SNAPSHOTS, "profiles");
        if let Some(most) = o.profiles.positions {
            if most == 0 || most > MAX_STREAMED_POSITIONS {
                c.fail("observe.profiles.positions", most, format!("1 to {MAX_STREAMED_POSITIONS}, or null for none"));
            }
        }
        if o.profiles.bins == 0 || o.profiles.bins > MAX_PROFILE_BINS {
            c.fail("observe.profiles.bins", o.profiles.bins, format!("1 to {MAX_PROFILE_BINS}"));
        } else {
            let every = o.profiles.every_t_star / o.profiles.bins as f64;
            let most = MAX_PROFILE_ROWS;
            if t_star.is_some_and(|t| o.profiles.every_t_star > 0.0 && t / every > most) {
                c.fail(
                    "observe.profiles.bins",
                    o.profiles.bins,
                    format!("fewer, or a longer every_t_star: the run would write more than {most:e} profile rows"),
                );
            }
        }
        if let Some(d) = o.transducer_diameter {
            if s.kind == SceneKind::Couette {
                c.range("observe.transducer_diameter", d, 0.0, 100.0, true);
            } else {
                c.fail("observe.transducer_diameter", d, "null (a transducer needs the plates of kind \"couette\")");
            }
        }
        if let Some(every) = o.snapshot_every_t_star {
            c.fail("observe.snapshot_every_t_star", every, "null: the field was removed (it never had an effect)");
        }
        let gamma = s.shear_rate;
        match o.sample_every {
            Some(Until::T(t)) => {
                c.range("observe.sample_every.t", t, 0.0, 1e12, true);
                let length = t_star.filter(|_| gamma > 0.0).map(|x| 2.0 * x / gamma).or(match self.run.until {
                    Some(Until::T(total)) => Some(total),
                    _ => None,
                });
                at_most(c, "observe.sample_every.t", t, length, MAX_SAMPLES, "samples");
            }
            Some(Until::TStar(t)) => {
                c.range("observe.sample_every.t_star", t, 0.0, 1e12, true);
                if !sheared || s.shear_rate == 0.0 {
                    c.fail("observe.sample_every.t_star", t, "only with a shear rate above 0");
                }
                at_most(c, "observe.sample_every.t_star", t, t_star, MAX_SAMPLES, "samples");
            }
            Some(Until::CollisionsPerParticle(x)) => {
                c.range("observe.sample_every.collisions_per_particle", x, 0.0, 1e9, true);
                let length = match self.run.until.unwrap_or(defaults::until(s.sheared())) {
                    Until::CollisionsPerParticle(total) => Some(total),
                    _ => None,
                };
                at_most(c, "observe.sample_every.collisions_per_particle", x, length, MAX_SAMPLES, "samples");
            }
            Some(Until::Events(n)) => c.fail("observe.sample_every.events", n, "t, t_star or collisions_per_particle"),
            None => {}
        }
    }

    /// Every problem of the spec at once (empty when it can run), section by section
    /// in the order of the spec's fields.
    pub fn validate(&self, capacity: Capacity) -> Result<(), Vec<FieldError>> {
        let mut c = Checker { errors: Vec::new() };
        self.check_scene(&mut c, capacity);
        self.check_plates(&mut c);
        self.check_initial(&mut c);
        self.check_material(&mut c);
        self.check_run(&mut c, capacity);
        self.check_observe(&mut c);
        if c.errors.is_empty() {
            Ok(())
        } else {
            Err(c.errors)
        }
    }

    /// The scene's size, its particles and its state.
    fn check_scene(&self, c: &mut Checker, capacity: Capacity) {
        let s = &self.scene;
        if s.particles == 0 || s.particles > capacity.max_particles {
            c.fail("scene.particles", s.particles, format!("1 to {}", capacity.max_particles));
        }
        // from a nanometre: far below it a sphere's volume σ³ loses its digits (at
        // 1e-200 it is 0, and the box's size with it)
        c.range("scene.diameter", s.diameter, 1e-9, 10.0, false);
        c.range("scene.density", s.density, 0.0, 1e5, true);
        c.range("scene.temperature", s.temperature, 0.0, 1e6, true);
        match s.initial {
            InitialSpec::Random if s.kind == SceneKind::Couette => {
                let filled = s.gap_fill_fraction();
                if s.solid_fraction.is_nan() || s.solid_fraction <= 0.0 || filled > MAX_RANDOM_SOLID_FRACTION_WITH_WALLS
                {
                    c.fail(
                        "scene.solid_fraction",
                        s.solid_fraction,
                        format!(
                            "(0, {:.4}]: with the hemispheres the gap would be {filled:.3} full (at most {MAX_RANDOM_SOLID_FRACTION_WITH_WALLS} for a random start)",
                            MAX_RANDOM_SOLID_FRACTION_WITH_WALLS * s.solid_fraction / filled
                        ),
                    );
                }
            }
            InitialSpec::Random => {
                c.range("scene.solid_fraction", s.solid_fraction, 0.0, MAX_RANDOM_SOLID_FRACTION, true)
            }
            _ => c.range("scene.solid_fraction", s.solid_fraction, 0.0, 0.74, true),
        }
        if s.kind != SceneKind::Box {
            let lo_open = s.kind == SceneKind::Couette;
            c.range("scene.shear_rate", s.shear_rate, 0.0, 1e4, lo_open);
        }
    }

    /// What only the plates of kind `couette` have: gravity, the gap, the
    /// hemispheres and the load.
    fn check_plates(&self, c: &mut Checker) {
        let s = &self.scene;
        if s.kind != SceneKind::Couette {
            if s.gravity != 0.0 {
                c.fail("scene.gravity", s.gravity, "0 (gravity needs walls: use kind \"couette\")");
            }
            if s.load.is_some() {
                c.fail("scene.load", &s.load, "null (load control needs kind \"couette\")");
            }
        } else {
            c.range("scene.gap", s.gap, 0.0, 100.0, true);
            c.range("scene.gravity", s.gravity, 0.0, 1e3, false);
            c.range("scene.wall_jitter", s.wall_jitter, 0.0, 1.0, false);
            if let Some(n) = s.wall_spheres_per_side.filter(|n| *n == 0 || *n > 1000) {
                c.fail("scene.wall_spheres_per_side", n, "1 to 1000");
            }
            if let Some(load) = &s.load {
                c.range("scene.load.force", load.force, 0.0, 1e9, true);
                if let Some(m) = load.plate_mass {
                    c.range("scene.load.plate_mass", m, 0.0, 1e9, true);
                }
                if let Some(k) = load.spring {
                    c.range("scene.load.spring", k, 0.0, 1e15, false);
                }
                if let Some(update) = load.update_t_star {
                    c.range("scene.load.update_t_star", update, 0.0, 1.0, true);
                }
                if s.drive != Drive::Top {
                    c.fail("scene.drive", "both", "\"top\" with load control (the loaded top plate is the driven one)");
                }
            }
        }
    }

    /// The start: random, layered or a restart.
    fn check_initial(&self, c: &mut Checker) {
        let s = &self.scene;
        match &s.initial {
            InitialSpec::Random => {}
            InitialSpec::Layered { solid_z_star } => {
                if s.kind != SceneKind::Couette {
                    c.fail("scene.initial.kind", "layered", "\"random\" for box and lees_edwards");
                } else if solid_z_star.iter().any(|z| !z.is_finite()) || solid_z_star[0] >= solid_z_star[1] {
                    c.fail("scene.initial.solid_z_star", solid_z_star, "[low, high] with low < high");
                }
            }
            InitialSpec::Restart { job, path, perturb } => {
                if job.is_some() == path.is_some() {
                    c.fail("scene.initial", &s.initial, "a restart names exactly one of job (service) or path (CLI)");
                }
                if let Some(perturb) = *perturb {
                    c.range("scene.initial.perturb", perturb, 0.0, 1e-3, true);
                }
            }
        }
    }

    /// The contact laws and the elastic constants.
    fn check_material(&self, c: &mut Checker) {
        let (s, m) = (&self.scene, &self.material);
        c.range("material.restitution.e0", m.restitution.e0(), 0.0, 1.0, false);
        if let RestitutionSpec::VelocityDependent { v0: Some(v0), .. } = m.restitution {
            c.range("material.restitution.v0", v0, 0.0, 1e6, true);
        }
        c.range("material.friction", m.friction, 0.0, f64::MAX, false);
        c.range("material.beta0", m.beta0, -1.0, 1.0, false);
        if let Some(mu) = m.wall_friction {
            if s.kind == SceneKind::Couette {
                c.range("material.wall_friction", mu, 0.0, f64::MAX, false);
            } else {
                c.fail("material.wall_friction", mu, "null (only the plates of kind \"couette\" have walls)");
            }
        }
        c.range("material.youngs_modulus", m.youngs_modulus, 0.0, 1e13, true);
        c.range("material.poisson_ratio", m.poisson_ratio, -1.0, 0.5, false);
        if let Some(tc) = m.tc {
            c.range("material.tc", tc, 0.0, 1e6, false);
        }
    }

    /// The run's length, its limits and its search.
    fn check_run(&self, c: &mut Checker, capacity: Capacity) {
        let (s, r) = (&self.scene, &self.run);
        let sheared = s.kind != SceneKind::Box;
        match r.until {
            Some(Until::T(t)) => c.range("run.until.t", t, 0.0, 1e12, true),
            Some(Until::TStar(t)) => {
                c.range("run.until.t_star", t, 0.0, 1e12, true);
                if !sheared || s.shear_rate == 0.0 {
                    c.fail("run.until.t_star", t, "only with a shear rate above 0 (use t or collisions_per_particle)");
                }
            }
            Some(Until::Events(n)) => {
                if n == 0 {
                    c.fail("run.until.events", n, "at least 1");
                }
            }
            Some(Until::CollisionsPerParticle(x)) => c.range("run.until.collisions_per_particle", x, 0.0, 1e9, true),
            None => {
                if s.kind == SceneKind::LeesEdwards && s.shear_rate == 0.0 {
                    c.fail(
                        "run.until",
                        serde_json::Value::Null,
                        "a value: the default t_star needs a shear rate above 0",
                    );
                }
            }
        }
        if r.max_events == Some(0) {
            c.fail("run.max_events", 0, "at least 1");
        }
        if let Some(w) = r.max_wall_seconds {
            c.range("run.max_wall_seconds", w, 0.0, 1e9, true);
            if let Some(limit) = capacity.max_job_seconds.filter(|&limit| w > limit) {
                c.fail("run.max_wall_seconds", w, format!("at most {limit} s: this server's --max-job-seconds"));
            }
        }
        c.range("run.overlap_tolerance", r.overlap_tolerance, 0.0, 0.5, true);
        if r.search == SearchSpec::Lists && s.kind == SceneKind::LeesEdwards {
            c.fail(
                "run.search",
                r.search,
                "auto or cells for lees_edwards: its images move, which lists cannot follow",
            );
        }
        if let Some(shell) = r.shell {
            if r.search == SearchSpec::Cells {
                c.fail("run.shell", shell, "null with search cells (a shell is the lists')");
            } else {
                c.range("run.shell", shell, 0.01, 2.0, false);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn errors(observe: &str) -> Vec<FieldError> {
        let spec = JobSpec::from_json(&format!(r#"{{"scene": {{"kind": "couette"}}, "observe": {observe}}}"#)).unwrap();
        spec.validate(Capacity::default()).err().unwrap_or_default()
    }

    /// Observe fields that once took a worker down (a panic, a 34 GB allocation, a
    /// flood of rows) are refused with their path, each alone; the defaults pass.
    #[test]
    fn observe_fields_are_bounded() {
        assert!(errors("{}").is_empty());
        for (observe, path) in [
            (r#"{"profiles": {"bins": 0}}"#, "observe.profiles.bins"),
            (r#"{"profiles": {"positions": 0}}"#, "observe.profiles.positions"),
            (r#"{"profiles": {"positions": 5001}}"#, "observe.profiles.positions"),
            (r#"{"profiles": {"bins": 4294967295}}"#, "observe.profiles.bins"),
            (r#"{"profiles": {"bins": 10000, "every_t_star": 0.1}}"#, "observe.profiles.bins"),
            (r#"{"profiles": {"every_t_star": 0}}"#, "observe.profiles.every_t_star"),
            (r#"{"stress_bin_t_star": 1e-300}"#, "observe.stress_bin_t_star"),
            (r#"{"stress_bin_t_star": 1e-7}"#, "observe.stress_bin_t_star"),
            (r#"{"q6": {"every_t_star": 0}}"#, "observe.q6.every_t_star"),
            (r#"{"q6": {"every_t_star": -1}}"#, "observe.q6.every_t_star"),
            (r#"{"q6": {"cutoff": 50}}"#, "observe.q6.cutoff"),
            (r#"{"q6": {"z_star": [0.2, 0.1]}}"#, "observe.q6.z_star"),
            (r#"{"sample_every": {"t": 1e-300}}"#, "observe.sample_every.t"),
            (r#"{"sample_every": {"t_star": 1e-9}}"#, "observe.sample_every.t_star"),
        ] {
            let e = errors(observe);
            assert_eq!(e.len(), 1, "{observe}: {e:?}");
            assert_eq!(e[0].path, path, "{observe}");
        }
        // the bound follows the run's length: fine bins over a short run are fine
        let short = JobSpec::from_json(
            r#"{"scene": {"kind": "couette"}, "run": {"until": {"t_star": 1}}, "observe": {"stress_bin_t_star": 1e-5}}"#,
        )
        .unwrap();
        assert!(short.validate(Capacity::default()).is_ok());
    }

    /// The load's default update interval keeps the plate's fall per interval at
    /// 10⁻³ σ: (W/M) Δt² = 10⁻³ σ for the paper's 400 N on its 0.36 kg of
    /// particles (Δt* = 1.2·10⁻⁴ at γ = 4 s⁻¹), and 0.002 for a light load.
    #[test]
    fn the_load_update_follows_from_the_load_over_the_plate_mass() {
        let mass = 4296.0 * 2500.0 * std::f64::consts::PI / 6.0 * 0.004f64.powi(3);
        let update = defaults::load_update_t_star(400.0, mass, 0.0, 0.004, 4.0);
        let dt = 2.0 * update / 4.0;
        assert!((400.0 / mass * dt * dt / 4e-6 - 1.0).abs() < 1e-12);
        assert!((update - 1.2e-4).abs() < 0.05e-4, "{update}");
        assert_eq!(defaults::load_update_t_star(0.1, mass, 0.0, 0.004, 4.0), 0.002);
        // the plate's weight counts: 0.1 N under gravity, (W/M + g) Δt² = 10⁻³ σ
        let heavy = defaults::load_update_t_star(0.1, mass, 9.81, 0.004, 4.0);
        let dt = 2.0 * heavy / 4.0;
        assert!(((0.1 / mass + 9.81) * dt * dt / 4e-6 - 1.0).abs() < 1e-12, "{heavy}");
    }

    /// A spec stored by an earlier version, with the removed field as null, still
    /// reads as the same spec; a value in it is refused by name.
    #[test]
    fn the_removed_snapshot_field_is_taken_only_as_null() {
        let old = JobSpec::from_json(r#"{"scene": {"kind": "box"}, "observe": {"snapshot_every_t_star": null}}"#);
        assert_eq!(old.unwrap(), JobSpec::from_json(r#"{"scene": {"kind": "box"}}"#).unwrap());
        let set = JobSpec::from_json(r#"{"scene": {"kind": "box"}, "observe": {"snapshot_every_t_star": 1}}"#).unwrap();
        let errors = set.validate(Capacity::default()).unwrap_err();
        assert_eq!(errors[0].path, "observe.snapshot_every_t_star");
        assert!(!serde_json::to_string(&set).unwrap().contains("snapshot"));
    }

    /// The search: lists only where images keep their places, a shell only for lists,
    /// and within its range; a stored spec without the fields reads as `auto`.
    #[test]
    fn the_search_and_its_shell_are_checked() {
        let paths = |scene: &str, run: &str| -> Vec<String> {
            let spec = JobSpec::from_json(&format!(r#"{{"scene": {{"kind": "{scene}"}}, "run": {run}}}"#)).unwrap();
            spec.validate(Capacity::default()).err().unwrap_or_default().into_iter().map(|e| e.path).collect()
        };
        assert!(paths("couette", r#"{"search": "lists", "shell": 0.4}"#).is_empty());
        assert!(paths("box", r#"{"search": "auto", "shell": 0.01}"#).is_empty());
        assert_eq!(paths("lees_edwards", r#"{"search": "lists", "until": {"t": 1}}"#), ["run.search"]);
        assert_eq!(paths("box", r#"{"search": "cells", "shell": 0.4}"#), ["run.shell"]);
        assert_eq!(paths("box", r#"{"shell": 0}"#), ["run.shell"]);
        assert_eq!(paths("box", r#"{"shell": 2.5}"#), ["run.shell"]);
        let old = JobSpec::from_json(r#"{"scene": {"kind": "box"}}"#).unwrap();
        assert_eq!((old.run.search, old.run.shell), (SearchSpec::Auto, None));
    }

    /// The plates' own μ: only where there are plates, μ ≥ 0 and finite (an
    /// infinite one is refused as it is read, by its path); a spec
    /// without it is written as before (no null field).
    #[test]
    fn the_wall_friction_is_checked() {
        let paths = |scene: &str, mu: &str| -> Vec<String> {
            let json = format!(r#"{{"scene": {{"kind": "{scene}"}}, "material": {{"wall_friction": {mu}}}}}"#);
            let spec = JobSpec::from_json(&json).unwrap();
            spec.validate(Capacity::default()).err().unwrap_or_default().into_iter().map(|e| e.path).collect()
        };
        assert!(paths("couette", "0.41").is_empty());
        assert!(paths("couette", "0").is_empty());
        assert_eq!(paths("couette", "-0.1"), ["material.wall_friction"]);
        let huge = r#"{"scene": {"kind": "couette"}, "material": {"wall_friction": 1e400}}"#;
        assert!(matches!(JobSpec::from_json(huge), Err(e) if e.to_string().contains("material.wall_friction")));
        assert_eq!(paths("box", "0.41"), ["material.wall_friction"]);
        let plain = JobSpec::from_json(r#"{"scene": {"kind": "couette"}}"#).unwrap();
        assert!(!serde_json::to_string(&plain).unwrap().contains("wall_friction"));
    }
}
