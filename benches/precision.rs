//! Study: what f64 loses on the paper's cell. Two runs of fig. 5's case (smooth
//! e0 0.93, γ = 4 s⁻¹, from the paper study's ordered start) whose starts differ in
//! the last bit of one coordinate: how fast their trajectories part, and whether
//! their observables differ by more than their statistical error. `cargo bench
//! --bench precision` prints Markdown (kept in docs/studies/precision.md); it needs
//! the ordered start, docs/paper/runs/order-r1/final_state.xyz (committed).

use granflow::job::{self, Control, Outcome};
use granflow::results::read_extended_xyz;
use granflow::scene::Snapshot;
use granflow::spec::{Capacity, JobSpec};

fn spec(t_star: f64) -> JobSpec {
    let text = include_str!("../examples/paper/central.json");
    let mut spec = JobSpec::from_json(text).expect("the fig. 5 spec");
    spec.run.until = Some(granflow::spec::Until::TStar(t_star));
    spec
}

fn run(t_star: f64, start: &Snapshot) -> Outcome {
    job::run(&spec(t_star), Capacity::default(), Some(start), &mut |_| Control::Continue).expect("scene")
}

/// RMS distance between the two runs' particles, in σ (nearest image in x and y).
fn separation(a: &Snapshot, b: &Snapshot, sigma: f64) -> f64 {
    let wrap = |d: f64, l: f64| d - l * (d / l).round();
    let sum: f64 = a
        .positions
        .iter()
        .zip(&b.positions)
        .map(|(p, q)| {
            let d = p - q;
            wrap(d.x, a.lengths[0]).powi(2) + wrap(d.y, a.lengths[1]).powi(2) + d.z.powi(2)
        })
        .sum();
    (sum / a.positions.len() as f64).sqrt() / sigma
}

/// A mean and its standard error.
type MeanSe = (f64, f64);

/// Mean and standard error of 10 block means.
fn blocks(xs: &[f64]) -> MeanSe {
    let size = xs.len() / 10;
    let means: Vec<f64> = xs.chunks(size).take(10).map(|c| c.iter().sum::<f64>() / c.len() as f64).collect();
    let m = means.iter().sum::<f64>() / 10.0;
    let var = means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 9.0;
    (m, (var / 10.0).sqrt())
}

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/paper/runs/order-r1/final_state.xyz");
    let text = std::fs::read_to_string(path).expect("the ordered start (docs/paper/runs/order-r1/final_state.xyz)");
    let start = read_extended_xyz(&text).expect("a state file");
    let mut nudged = start.clone();
    // the next double after particle 0's x: a change of one unit in the last place
    nudged.positions[0].x = f64::from_bits(nudged.positions[0].x.to_bits() + 1);
    let sigma = spec(1.0).scene.diameter;
    println!("| t* | collisions per particle | RMS separation (σ) |");
    println!("|---|---|---|");
    for t_star in [0.01, 0.03, 0.1, 0.3, 1.0, 3.0] {
        let (a, b) = (run(t_star, &start), run(t_star, &nudged));
        let per_particle = 2.0 * a.summary.collisions as f64 / a.summary.scene.particles as f64;
        println!("| {t_star} | {per_particle:.1} | {:.2e} |", separation(&a.final_state, &b.final_state, sigma));
    }
    let t_star = 40.0;
    let (a, b) = (run(t_star, &start), run(t_star, &nudged));
    println!();
    println!("| observable over t* = 20–40 | start | start nudged by 1 ulp | difference / its standard error |");
    println!("|---|---|---|---|");
    let window = |o: &Outcome, f: fn(&granflow::observe::wall_stress::StressRow) -> f64| {
        let from = o.summary.averaging.from_t;
        blocks(&o.stress.iter().filter(|r| r.t >= from).map(f).collect::<Vec<_>>())
    };
    let q6 = |o: &Outcome| blocks(&o.q6.iter().filter(|r| r.t_star >= 20.0).filter_map(|r| r.q6).collect::<Vec<_>>());
    let rows: [(&str, MeanSe, MeanSe); 3] = [
        ("mean P*, top plate", window(&a, |r| r.p_star_top), window(&b, |r| r.p_star_top)),
        ("mean P*, bottom plate", window(&a, |r| r.p_star_bottom), window(&b, |r| r.p_star_bottom)),
        ("Q6 in 0.01 ≤ Z* ≤ 0.2", q6(&a), q6(&b)),
    ];
    for (name, (ma, sa), (mb, sb)) in rows {
        println!("| {name} | {ma:.4} ± {sa:.4} | {mb:.4} ± {sb:.4} | {:.2} |", (ma - mb) / sa.hypot(sb));
    }
    let ks = |o: &Outcome| o.summary.stress.as_ref().map_or(f64::NAN, |s| s.top.gaussian.map_or(f64::NAN, |g| g.ks));
    let best = |o: &Outcome| o.summary.stress.as_ref().and_then(|s| s.top.best_fit).map(|f| format!("{f:?}"));
    println!(
        "| top PDF: best fit, KS of the Gaussian | {:?}, {:.3} | {:?}, {:.3} | |",
        best(&a),
        ks(&a),
        best(&b),
        ks(&b)
    );
}
