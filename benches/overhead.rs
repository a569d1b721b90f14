//! Bench command: what a job adds to the bare engine (#29's "at most 5 %").
//! `cargo bench --bench overhead` runs, alternately and one after the other on
//! the same spec and seed, `job::run` (the observers, samples, snapshots, stall
//! watch and progress of `granflow run`) and the engine alone from the same built
//! scene with no observer, both to the spec's stop; it prints each pair's
//! collisions per second and their ratio. The scenes: the elastic box (N = 4000,
//! φ = 0.5) and the paper's cell from random (smooth e0 0.93, γ = 4 s⁻¹, a short
//! t*). GRANFLOW_BENCH_PAIRS sets the alternations (default 3).

use std::time::Instant;

use granflow::engine::boundary::Boundary;
use granflow::engine::field::NoGravity;
use granflow::engine::lists::Search;
use granflow::engine::{Cells, Engine, Rough, Smooth, Start, Surface};
use granflow::job::{self, Control};
use granflow::scene::{self, Geometry, Scene, SearchChoice};
use granflow::spec::{Capacity, JobSpec};

const BOX: &str = r#"{"scene": {"kind": "box", "particles": 4000, "diameter": 1.0, "density": 1.909859317102744,
    "solid_fraction": 0.5, "temperature": 1.0},
  "material": {"restitution": {"model": "constant", "e0": 1.0}},
  "run": {"until": {"collisions_per_particle": 2000}, "seed": 1}}"#;

fn main() {
    let pairs: usize = std::env::var("GRANFLOW_BENCH_PAIRS").ok().and_then(|p| p.parse().ok()).unwrap_or(3);
    let mut cell: serde_json::Value =
        serde_json::from_str(include_str!("../examples/paper/order.json")).expect("the paper's ordering spec");
    cell["run"]["until"] = serde_json::json!({"t_star": 5.0});
    println!("| scene | pair | job collisions/s | engine collisions/s | job / engine |");
    println!("|---|---|---|---|---|");
    for (name, text) in [("box N = 4000, φ = 0.5", BOX.to_string()), ("paper's cell, t* = 5", cell.to_string())] {
        let spec = JobSpec::from_json(&text).expect("bench spec");
        for pair in 1..=pairs {
            let job = job_rate(&spec);
            let bare = engine_rate(&spec);
            println!("| {name} | {pair} | {job:.0} | {bare:.0} | {:.3} |", job / bare);
        }
    }
}

/// Collisions per second of `granflow run`'s job (the scene's build not counted).
fn job_rate(spec: &JobSpec) -> f64 {
    let outcome = job::run(spec, Capacity::default(), None, &mut |_| Control::Continue).expect("job runs");
    outcome.summary.collisions_per_second
}

/// Collisions per second of the engine alone, from the same scene to the same stop.
fn engine_rate(spec: &JobSpec) -> f64 {
    let scene = scene::build(spec, Capacity::default(), None).expect("scene builds");
    match &scene.geometry {
        Geometry::Periodic { lengths } => with_search(&scene, granflow::engine::boundary::Periodic::new(*lengths)),
        Geometry::Couette { walls, gravity } if *gravity == 0.0 => with_search(&scene, (**walls).clone()),
        _ => panic!("the bench's scenes are a box and the paper's cell without gravity"),
    }
}

fn with_search<B: Boundary>(scene: &Scene, boundary: B) -> f64 {
    match scene.search {
        SearchChoice::Lists(lists) => with_surface(scene, boundary, lists),
        SearchChoice::Cells => with_surface(scene, boundary, Cells),
    }
}

fn with_surface<B: Boundary, N: Search>(scene: &Scene, boundary: B, search: N) -> f64 {
    if scene.law.is_smooth() {
        advance::<B, Smooth, N>(scene, boundary, search)
    } else {
        advance::<B, Rough, N>(scene, boundary, search)
    }
}

fn advance<B: Boundary, S: Surface, N: Search>(scene: &Scene, boundary: B, search: N) -> f64 {
    let start = Start { positions: &scene.positions, velocities: &scene.velocities, spins: &scene.spins };
    let started = Instant::now();
    let mut engine: Engine<B, S, NoGravity, N> =
        Engine::new(start, boundary, NoGravity, scene.law, scene.spheres, scene.limits, search).expect("engine starts");
    engine.advance(scene.stop, &mut ()).expect("engine runs");
    engine.counters().collisions as f64 / started.elapsed().as_secs_f64()
}
