//! The engine with neighbour lists against the engine with cells, from the same start:
//! the same collisions (pair and wall) in the same order, at the same times to
//! roundoff, in the periodic box and in the Couette cell with and without gravity and
//! under a load. The two engines round positions at different instants (cell
//! crossings against shell exits), so their trajectories part at last: chaos
//! amplifies a difference of 10⁻¹⁶ by about e per mean free time. The tests ask for
//! agreement over a prefix that is well within that horizon.

use granflow::engine::boundary::Boundary;
use granflow::engine::field::{Field, Gravity, NoGravity};
use granflow::engine::lists::Search;
use granflow::engine::{
    Cells, CollisionRecord, Engine, Lists, Observer, Rough, Smooth, Start, Stop, Surface, WallRecord,
};
use granflow::scene::{self, Geometry, Scene};
use granflow::spec::{Capacity, JobSpec};
use serde_json::{json, Value};

/// An executed collision: time, particle, partner (a particle, or a wall sphere
/// offset past the particles).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Event {
    t: f64,
    i: usize,
    j: usize,
}

#[derive(Default)]
struct Log(Vec<Event>);

impl Observer for Log {
    fn collision(&mut self, r: &CollisionRecord) {
        self.0.push(Event { t: r.t, i: r.i.min(r.j), j: r.i.max(r.j) });
    }
    fn wall(&mut self, r: &WallRecord) {
        self.0.push(Event { t: r.t, i: r.i, j: usize::MAX - 2 * r.sphere as usize - r.plate as usize });
    }
}

fn build(spec: Value) -> Scene {
    let spec = JobSpec::from_json(&spec.to_string()).expect("spec");
    scene::build(&spec, Capacity::default(), None).expect("scene")
}

/// The first `collisions` pair collisions of `scene` and the wall collisions among them.
fn trace<B: Boundary, S: Surface, F: Field, N: Search>(
    scene: &Scene,
    boundary: B,
    field: F,
    search: N,
    collisions: u64,
) -> Vec<Event> {
    let start = Start { positions: &scene.positions, velocities: &scene.velocities, spins: &scene.spins };
    let mut engine = Engine::<B, S, F, N>::new(start, boundary, field, scene.law, scene.spheres, scene.limits, search)
        .expect("engine");
    let mut log = Log::default();
    engine.advance(Stop { collisions, ..Stop::at_time(f64::INFINITY) }, &mut log).expect("advance");
    log.0
}

/// How many events agree from the start: the same particles, at times equal to
/// `tolerance` (relative).
fn agreeing_prefix(cells: &[Event], lists: &[Event], tolerance: f64) -> usize {
    let agree = |a: &Event, b: &Event| (a.i, a.j) == (b.i, b.j) && (a.t - b.t).abs() <= tolerance * a.t.abs();
    cells.iter().zip(lists).take_while(|(a, b)| agree(a, b)).count()
}

/// Runs both engines for `collisions` pair collisions; returns how many events agree
/// to 10⁻⁹. Where the partners first differ, the times must have parted already (by
/// more than 10⁻¹² before it): a collision one engine missed would change the
/// partners while the times still agreed.
fn compare<B: Boundary + Clone, S: Surface, F: Field>(scene: &Scene, boundary: B, field: F, collisions: u64) -> usize {
    let cells = trace::<B, S, F, _>(scene, boundary.clone(), field, Cells, collisions);
    let lists = trace::<B, S, F, _>(scene, boundary, field, Lists::tuned(0.5), collisions);
    let (close, exact) = (agreeing_prefix(&cells, &lists, 1e-9), agreeing_prefix(&cells, &lists, 1e-12));
    let paired = cells.iter().zip(&lists).take_while(|(a, b)| (a.i, a.j) == (b.i, b.j)).count();
    eprintln!("of {} events, {exact} agree to 1e-12, {close} to 1e-9, {paired} in their partners", cells.len());
    assert!(
        paired == cells.len().min(lists.len()) || exact < paired,
        "partners differ at event {paired} on agreeing times"
    );
    close
}

/// An elastic box of 2000 spheres at φ = 0.5 from a random start: the first 20,000
/// events (10 collisions per particle) agree; they part after 38,394.
#[test]
fn the_box_collides_as_with_cells() {
    let scene = build(json!({
        "scene": {"kind": "box", "particles": 2000, "diameter": 1.0, "density": 1.9098593171027443,
                  "solid_fraction": 0.5, "temperature": 1.0},
        "material": {"restitution": {"model": "constant", "e0": 1.0}},
        "run": {"seed": 4}
    }));
    let Geometry::Periodic { lengths } = scene.geometry else { unreachable!() };
    let same = compare::<_, Smooth, _>(&scene, granflow::engine::boundary::Periodic::new(lengths), NoGravity, 100_000);
    assert!(same >= 20_000, "only {same} agree");
}

/// The paper's kind of cell, rough inelastic spheres between sliding hemisphere
/// plates: with and without gravity, and under a load on a spring. The first 15,000
/// events agree; they part after 47,655, 27,202 and 24,157.
#[test]
fn the_couette_cell_collides_as_with_cells() {
    let cell = |extra: Value| {
        let mut spec = json!({
            "scene": {"kind": "couette", "particles": 800, "diameter": 0.004, "density": 2500.0,
                      "solid_fraction": 0.5, "gap": 0.024, "wall_spheres_per_side": 10,
                      "shear_rate": 10.0, "temperature": 1e-3},
            "material": {"restitution": {"model": "velocity_dependent", "e0": 0.9}, "friction": 0.2},
            "run": {"seed": 3}
        });
        for (k, v) in extra.as_object().unwrap() {
            spec["scene"][k] = v.clone();
        }
        build(spec)
    };
    for (name, extra) in [
        ("level", json!({})),
        ("gravity", json!({"gravity": 9.81})),
        ("loaded", json!({"drive": "top", "load": {"force": 0.05}})),
    ] {
        let scene = cell(extra);
        let Geometry::Couette { walls, gravity } = &scene.geometry else { unreachable!() };
        let walls = (**walls).clone();
        let same = if *gravity > 0.0 {
            compare::<_, Rough, _>(&scene, walls, Gravity(*gravity), 100_000)
        } else {
            compare::<_, Rough, _>(&scene, walls, NoGravity, 100_000)
        };
        assert!(same >= 15_000, "{name}: only {same} agree");
    }
}
