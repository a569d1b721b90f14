//! The probes: what would melt the crystal where the paper's rough spheres do not,
//! and the constructed start against the shear-grown one.

use super::report::Report;
use crate::study::analysis::{fixed, melts, pm, q6_plateau, solid_plateau};
use crate::study::readback::Run;

fn pm_or_dash(p: Option<(f64, f64)>) -> String {
    p.map_or("–".into(), pm)
}

/// One run's order from start to end, as table cells.
fn order_cells(run: &Run) -> Vec<String> {
    let first = run.q6.first();
    vec![
        fixed(first.and_then(|q| q.q6).unwrap_or(f64::NAN), 3),
        pm_or_dash(q6_plateau(run)),
        fixed(first.and_then(|q| q.solid_like).unwrap_or(f64::NAN), 3),
        pm_or_dash(solid_plateau(run)),
        melts(run).unwrap_or("–").to_string(),
        fixed(run.summary.t_star.unwrap_or(f64::NAN), 0),
    ]
}

pub(super) fn all(r: &mut Report) {
    let mut rows = Vec::new();
    for (name, what) in [
        ("central-glass-r1", "glass (e0 0.84, μ 0.41, β0 0): the paper's"),
        ("melt-glass-beta0.5", "glass with β0 = 0.5 (a tangential rebound)"),
        ("melt-glass-beta-0.5", "glass with β0 = −0.5"),
        ("melt-mu1", "μ = 1 (e0 0.84)"),
        ("melt-e0.5", "smooth, e0 0.5"),
        ("melt-wall-friction", "e0 0.84, μ 0.41 on the plates' contacts only (smooth among themselves)"),
        ("melt-sphere-friction", "glass with smooth plates (μ 0.41 among the spheres, 0 on the plates)"),
        ("melt-long-glass", "glass, t* = 450"),
        ("layered", "smooth e0 0.93 from the constructed start (an fcc slab in 0.01 ≤ Z* ≤ 0.2, random fluid)"),
    ] {
        let Some(run) = r.run(name) else { continue };
        let mut row = vec![name.to_string(), what.to_string()];
        row.extend(order_cells(run));
        rows.push(row);
    }
    r.table(
        "What would melt the crystal",
        "From the first replica's crystal at γ = 4 s⁻¹ (the constructed start from its own fcc slab): Q6 and the solid-like share in the slab of the start's crystal, at the start and over the second half (block mean ± standard error), and whether it melts (the share over the second half below half its start). The paper fixes e0 and μ for its two materials but not β0 (ours 0, rolling without slipping), V0 of eq. 2, nor the law of the hemisphere contacts (ours: the same as between spheres; the two rows with μ on one kind of contact only measure what each contributes).",
        &["run", "what differs", "Q6 at the start", "Q6, second half", "solid-like at the start", "solid-like, second half", "the crystal", "t*"],
        rows,
    );
}
