//! Study: error against run time. The statistical error of Z = P/(nT) (elastic box,
//! N = 2000, φ = 0.45; spread over 4 seeds against Carnahan–Starling) and the
//! energy drift, for runs of growing length. `cargo bench --bench study` prints a
//! Markdown table (its output is kept in docs/error-vs-time.md).

use granflow::job::{self, Control};
use granflow::spec::{Capacity, JobSpec};

fn main() {
    let z_cs = 9.3847;
    println!("| collisions per particle | wall s per run | Z (mean of 4) | std of Z | |Z − Z_CS|/Z_CS | max |energy residual| |");
    println!("|---|---|---|---|---|---|");
    for cpp in [25.0, 50.0, 100.0, 200.0, 400.0, 800.0] {
        let mut z = Vec::new();
        let mut wall = 0.0;
        let mut residual: f64 = 0.0;
        for seed in 1..=4 {
            let spec = JobSpec::from_json(&format!(
                r#"{{"scene": {{"kind": "box", "particles": 2000, "diameter": 1.0, "density": {rho},
                     "solid_fraction": 0.45, "temperature": 1.0}},
                    "material": {{"restitution": {{"model": "constant", "e0": 1.0}}}},
                    "run": {{"until": {{"collisions_per_particle": {cpp}}}, "seed": {seed}}}}}"#,
                rho = 6.0 / std::f64::consts::PI
            ))
            .expect("study spec");
            let out = job::run(&spec, Capacity::default(), None, &mut |_| Control::Continue).expect("scene");
            z.push(out.summary.pressure_reduced.expect("Z"));
            wall += out.summary.wall_seconds;
            residual = residual.max(out.summary.energy.residual.abs());
        }
        let mean = z.iter().sum::<f64>() / 4.0;
        let std = (z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 3.0).sqrt();
        println!(
            "| {cpp} | {:.3} | {mean:.4} | {std:.4} | {:.2e} | {residual:.1e} |",
            wall / 4.0,
            (mean - z_cs).abs() / z_cs
        );
    }
}
