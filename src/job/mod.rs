//! One job from spec to outcome: build the scene, drive the engine between sample
//! instants, average in the second half of the run, and report cost and error
//! beside the results. No I/O: the caller writes files and shows progress.

mod drive;
mod probes;
mod progress;
mod record;
mod report;
mod schedule;

pub use progress::{Control, Progress, Update, RECENT_SECONDS};
pub use report::*;

use std::time::Instant;

use crate::engine::boundary::{Boundary, LeesEdwards, Periodic};
use crate::engine::field::{Field, Gravity, NoGravity};
use crate::engine::{Rough, Smooth};
use crate::scene::{self, Geometry, Scene, SceneError, Snapshot};
use crate::spec::{Capacity, JobSpec};
use drive::drive;

/// Runs `spec` to its end, calling `on_progress` about every 0.1 s of work with the
/// progress and the stress bins and Q6 values completed since the last call;
/// `restart` is the snapshot a `restart` start continues from.
pub fn run(
    spec: &JobSpec,
    capacity: Capacity,
    restart: Option<&Snapshot>,
    on_progress: &mut dyn FnMut(&Update) -> Control,
) -> Result<Outcome, SceneError> {
    // setup (a packing) answers cancel and shutdown too
    let setup = Instant::now();
    let mut stop = || on_progress(&Update::setup(setup.elapsed().as_secs_f64())) == Control::Cancel;
    let scene = scene::build_stoppable(spec, capacity, restart, &mut stop)?;
    let outcome = match &scene.geometry {
        Geometry::Periodic { lengths } => with_surface(spec, &scene, Periodic::new(*lengths), NoGravity, on_progress),
        Geometry::LeesEdwards { lengths, shear_rate } => {
            with_surface(spec, &scene, LeesEdwards::new(*lengths, *shear_rate), NoGravity, on_progress)
        }
        Geometry::Couette { walls, gravity } if *gravity > 0.0 => {
            with_surface(spec, &scene, (**walls).clone(), Gravity(*gravity), on_progress)
        }
        Geometry::Couette { walls, .. } => with_surface(spec, &scene, (**walls).clone(), NoGravity, on_progress),
    };
    Ok(outcome)
}

/// Rough spheres only when there is friction: smooth ones never touch spins.
fn with_surface<B: Boundary, F: Field>(
    spec: &JobSpec,
    scene: &Scene,
    boundary: B,
    field: F,
    on_progress: &mut dyn FnMut(&Update) -> Control,
) -> Outcome {
    if scene.law.is_smooth() {
        drive::<B, Smooth, F>(spec, scene, boundary, field, on_progress)
    } else {
        drive::<B, Rough, F>(spec, scene, boundary, field, on_progress)
    }
}
