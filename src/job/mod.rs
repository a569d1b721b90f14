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
use crate::engine::lists::Search;
use crate::engine::{Cells, Rough, Smooth};
use crate::scene::{self, Geometry, Scene, SceneError, SearchChoice, Snapshot};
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
    let sheared = spec.scene.sheared();
    let mut stop = || on_progress(&Update::setup(setup.elapsed().as_secs_f64(), sheared)) == Control::Cancel;
    let scene = scene::build_stoppable(spec, capacity, restart, &mut stop)?;
    // the run's clock goes on from the setup's: a job's wall time never goes back
    let built = setup.elapsed().as_secs_f64();
    let on_progress = &mut |u: &Update| {
        let progress = Progress { wall_seconds: u.progress.wall_seconds + built, ..u.progress };
        on_progress(&Update { progress, ..*u })
    };
    let mut outcome = match &scene.geometry {
        Geometry::Periodic { lengths } => searched(spec, &scene, Periodic::new(*lengths), NoGravity, on_progress),
        // its images move, which lists cannot follow (the scene chose cells)
        Geometry::LeesEdwards { lengths, shear_rate } => {
            let boundary = LeesEdwards::new(*lengths, *shear_rate);
            with_surface(spec, &scene, boundary, NoGravity, Cells, on_progress)
        }
        Geometry::Couette { walls, gravity } if *gravity > 0.0 => {
            searched(spec, &scene, (**walls).clone(), Gravity(*gravity), on_progress)
        }
        Geometry::Couette { walls, .. } => searched(spec, &scene, (**walls).clone(), NoGravity, on_progress),
    };
    outcome.summary.wall_seconds += built;
    Ok(outcome)
}

/// The engine with the search the scene chose.
fn searched<B: Boundary, F: Field>(
    spec: &JobSpec,
    scene: &Scene,
    boundary: B,
    field: F,
    on_progress: &mut dyn FnMut(&Update) -> Control,
) -> Outcome {
    match scene.search {
        SearchChoice::Lists(lists) => with_surface(spec, scene, boundary, field, lists, on_progress),
        SearchChoice::Cells => with_surface(spec, scene, boundary, field, Cells, on_progress),
    }
}

/// Rough spheres only when there is friction: smooth ones never touch spins.
fn with_surface<B: Boundary, F: Field, N: Search>(
    spec: &JobSpec,
    scene: &Scene,
    boundary: B,
    field: F,
    search: N,
    on_progress: &mut dyn FnMut(&Update) -> Control,
) -> Outcome {
    if scene.law.is_smooth() {
        drive::<B, Smooth, F, N>(spec, scene, boundary, field, search, on_progress)
    } else {
        drive::<B, Rough, F, N>(spec, scene, boundary, field, search, on_progress)
    }
}
