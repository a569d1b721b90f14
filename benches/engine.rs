//! Criterion benchmark of the event loop: elastic box, N = 4000, φ = 0.5,
//! T = m = σ = 1, single thread, with the cells and with neighbour lists (the tuned
//! shell) in one run. Throughput is in pair collisions; the events per collision
//! (cell crossings or shell exits added) are printed once for each.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use granflow::engine::boundary::Periodic;
use granflow::engine::field::NoGravity;
use granflow::engine::lists::Search;
use granflow::engine::{Cells, Engine, Limits, Lists, Smooth, Start, Stop};
use granflow::results;
use granflow::scene::{self, Geometry, Snapshot};
use granflow::spec::{Capacity, JobSpec};

const COLLISIONS_PER_ITERATION: u64 = 100_000;

/// An elastic box of `n` unit spheres at solid fraction `phi`, warmed up. The relaxed
/// packing of a size is made once and kept in the target's tmp directory (at 10⁶ it
/// takes about 50 s); later runs restart from it, its numbers read back exactly.
pub fn elastic_box<N: Search>(n: u64, phi: f64, search: N) -> Engine<Periodic, Smooth, NoGravity, N> {
    let (scene, lengths) = random_box(n, phi);
    warmed(&scene, &scene.positions, lengths, search)
}

/// The relaxed random packing of `n` unit spheres at `phi` (made once, then cached)
/// and its box.
fn random_box(n: u64, phi: f64) -> (scene::Scene, [f64; 3]) {
    let cache = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("bench-box-{n}-{phi}.xyz"));
    let cached = std::fs::read_to_string(&cache).ok().and_then(|text| results::read_extended_xyz(&text).ok());
    let initial = if cached.is_some() { r#"{"kind": "restart", "path": "cache"}"# } else { r#"{"kind": "random"}"# };
    let spec = JobSpec::from_json(&format!(
        r#"{{"scene": {{"kind": "box", "particles": {n}, "diameter": 1.0, "density": {rho},
             "solid_fraction": {phi}, "temperature": 1.0, "initial": {initial}}},
            "material": {{"restitution": {{"model": "constant", "e0": 1.0}}}}}}"#,
        rho = 6.0 / std::f64::consts::PI
    ))
    .expect("bench spec");
    let s = scene::build(&spec, Capacity::default(), cached.as_ref()).expect("bench scene");
    // the snapshot's copy of the state is not needed past here (at 10⁶, 48 MB of peak memory)
    let was_cached = cached.is_some();
    drop(cached);
    if !was_cached {
        let snapshot = Snapshot {
            lengths: [s.derived.lx, s.derived.ly, s.derived.lz],
            positions: s.positions.clone(),
            velocities: s.velocities.clone(),
            ..Snapshot::default()
        };
        // a cache that cannot be written only costs the next run its setup time
        let _ = std::fs::write(&cache, results::extended_xyz(&snapshot));
    }
    let Geometry::Periodic { lengths } = s.geometry else { unreachable!("box is periodic") };
    (s, lengths)
}

/// An elastic fcc crystal of 4k³ unit spheres at solid fraction `phi`, with the
/// velocities of the random box of that size at φ = 0.3, warmed up.
pub fn fcc_box<N: Search>(k: usize, phi: f64, search: N) -> Engine<Periodic, Smooth, NoGravity, N> {
    let (mut scene, _) = random_box((4 * k * k * k) as u64, 0.3);
    let a = (4.0 * std::f64::consts::PI / (6.0 * phi)).cbrt();
    let basis = [[0.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]];
    let mut positions = Vec::new();
    for (x, y, z) in (0..k).flat_map(|x| (0..k).flat_map(move |y| (0..k).map(move |z| (x, y, z)))) {
        for b in basis {
            let site = [x as f64 + b[0] + 0.25, y as f64 + b[1] + 0.25, z as f64 + b[2] + 0.25];
            positions.push(granflow::physics::Vec3::from(site) * a);
        }
    }
    scene.positions = positions;
    let l = k as f64 * a;
    warmed(&scene, &scene.positions, [l; 3], search)
}

/// An engine on `scene`'s velocities and laws from `positions`, after 5 collisions
/// per particle (which leave a packing's structure behind).
fn warmed<N: Search>(
    scene: &scene::Scene,
    positions: &[granflow::physics::Vec3],
    lengths: [f64; 3],
    search: N,
) -> Engine<Periodic, Smooth, NoGravity, N> {
    let start = Start { positions, velocities: &scene.velocities, spins: &scene.spins };
    let limits = Limits::default();
    let mut engine = Engine::new(start, Periodic::new(lengths), NoGravity, scene.law, scene.spheres, limits, search)
        .expect("engine");
    let warm = Stop { collisions: 5 * positions.len() as u64 / 2, ..Stop::at_time(f64::INFINITY) };
    engine.advance(warm, &mut ()).expect("warm-up");
    engine
}

fn bench_elastic_box(c: &mut Criterion) {
    let mut group = c.benchmark_group("elastic_box_n4000_phi0.5");
    group.sample_size(20);
    group.throughput(Throughput::Elements(COLLISIONS_PER_ITERATION));
    measure(&mut group, "cells", elastic_box(4000, 0.5, Cells));
    measure(&mut group, "lists", elastic_box(4000, 0.5, Lists::tuned(0.5)));
    group.finish();
}

fn measure<N: Search>(
    group: &mut criterion::BenchmarkGroup<criterion::measurement::WallTime>,
    name: &str,
    mut engine: Engine<Periodic, Smooth, NoGravity, N>,
) {
    let before = *engine.counters();
    group.bench_function(name, |b| {
        b.iter(|| {
            let target = engine.counters().collisions + COLLISIONS_PER_ITERATION;
            engine.advance(Stop { collisions: target, ..Stop::at_time(f64::INFINITY) }, &mut ()).expect("advance");
        })
    });
    let after = engine.counters();
    let collisions = after.collisions - before.collisions;
    let events = after.events() - before.events();
    println!(
        "{name}: events per collision {:.4} ({events} events, {collisions} collisions)",
        events as f64 / collisions as f64
    );
}

criterion_group!(benches, bench_elastic_box);
criterion_main!(benches);
