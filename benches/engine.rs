//! Criterion benchmark of the event loop: elastic box, N = 4000, φ = 0.5,
//! T = m = σ = 1, single thread. Throughput is in pair collisions; the events per
//! collision (cell crossings added) are printed once.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use granflow::engine::boundary::Periodic;
use granflow::engine::field::NoGravity;
use granflow::engine::{Engine, Limits, Smooth, Start, Stop};
use granflow::scene::{self, Geometry, Snapshot};
use granflow::spec::{Capacity, JobSpec};
use granflow::store::results;

const COLLISIONS_PER_ITERATION: u64 = 100_000;

/// An elastic box of `n` unit spheres at solid fraction `phi`, warmed up. The relaxed
/// packing of a size is made once and kept in the target's tmp directory (at 10⁶ it
/// takes about 50 s); later runs restart from it, its numbers read back exactly.
pub fn elastic_box(n: u64, phi: f64) -> Engine<Periodic, Smooth> {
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
    if cached.is_none() {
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
    let start = Start { positions: &s.positions, velocities: &s.velocities, spins: &s.spins };
    let mut engine =
        Engine::new(start, Periodic::new(lengths), NoGravity, s.law, s.spheres, Limits::default()).expect("engine");
    // leave the packing's structure behind: 5 collisions per particle
    let warm = Stop { collisions: 5 * n / 2, ..Stop::at_time(f64::INFINITY) };
    engine.advance(warm, &mut ()).expect("warm-up");
    engine
}

fn bench_elastic_box(c: &mut Criterion) {
    let mut engine = elastic_box(4000, 0.5);
    let mut group = c.benchmark_group("elastic_box_n4000_phi0.5");
    group.sample_size(20);
    group.throughput(Throughput::Elements(COLLISIONS_PER_ITERATION));
    let before = *engine.counters();
    group.bench_function("collisions", |b| {
        b.iter(|| {
            let target = engine.counters().collisions + COLLISIONS_PER_ITERATION;
            engine.advance(Stop { collisions: target, ..Stop::at_time(f64::INFINITY) }, &mut ()).expect("advance");
        })
    });
    group.finish();
    let after = engine.counters();
    let collisions = after.collisions - before.collisions;
    let events = after.events() - before.events();
    println!(
        "events per collision: {:.4} ({events} events, {collisions} collisions)",
        events as f64 / collisions as f64
    );
}

criterion_group!(benches, bench_elastic_box);
criterion_main!(benches);
