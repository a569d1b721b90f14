//! The paper's cell (its definitions, fig. 2) and its start: the ordering runs'
//! crystals, replica by replica (figs. 2–3, section 3.1).

use super::cases::{LENGTHS_MM, REPLICAS};
use super::claims::{Claim, Measure, Ours};
use super::panels::{profile_panel, projection_panel};
use super::report::Report;
use super::statements;
use crate::physics::kinetic::sphere_volume;
use crate::study::analysis::{by_layers, crystal, fixed, q6_plateau, q6_series, slab_q6, structure, Crystal, Side};
use crate::study::figures::{Mark, Panel, Series, PALETTE};
use crate::study::readback::Run;
use crate::study::StudyError;

/// The ordering runs of the replicas that finished.
fn replicas<'a>(r: &Report<'a>) -> Vec<(String, &'a Run)> {
    (1..=REPLICAS).filter_map(|k| Some((format!("order-r{k}"), r.run(&format!("order-r{k}"))?))).collect()
}

/// The crystal of a run's final state.
pub(super) fn crystal_of(run: &Run) -> Option<Crystal> {
    crystal(&run.final_state, run.spec.scene.diameter)
}

/// The cell: its definitions and arithmetic, and fig. 2(b–c), the hemisphere
/// centres of each plate.
pub(super) fn cell(r: &mut Report) -> Result<(), StudyError> {
    let Some(run) = r.run("order-r1") else { return Ok(()) };
    let s = &run.spec.scene;
    let (lx, lz, sigma) = (run.summary.scene.lx, run.summary.scene.lz, s.diameter);
    let per_side = s.wall_spheres_per_side() as f64;
    let v = sphere_volume(sigma);
    let n = s.particles as f64;
    r.text(
        "The cell",
        format!(
            "The paper gives its cell by {N} spheres of σ = {sigma_mm} mm, a gap of {lz_mm} mm, plates of {n_w}² hemispheres \"randomly perturbing the corresponding positions in a regular array, however, no pair of hemispheres overlapped\", \"a nominal solid volume fraction of 0.6 with the density of the interior particles lower than the nominal value, namely 0.568\". It does not give Lx or its definitions of the two fractions.\n\n\
             - No two hemispheres overlap only if the spacing Lx/{n_w} is at least σ: **Lx ≥ {least:.1} mm**.\n\
             - We read *interior* as the particles' volume over the room between the plates' hemisphere centres less the hemispheres' halves in it, N V / (Lx² Lz − {n_w2} V), and *nominal* as their volume over the room between the hemispheres' tips, N V / (Lx² (Lz − σ)), with V = πσ³/6. Interior = 0.568 gives Lx = {lx_mm:.2} mm, and then nominal = {nominal:.4} (the paper: 0.6). Over the whole room between the centres, N V / (Lx² Lz) = **{phi:.4}**: `scene.solid_fraction` of `examples/paper/order.json`.\n\
             - The earlier study set `solid_fraction` 0.568 over the whole room, Lx = 78.62 mm: a spacing of 3.93 mm under σ, so even the unperturbed arrays overlapped. That cell is kept as a probe (`order-dense`, with 19 × 19 hemispheres so that they fit).\n\
             - The hemispheres are perturbed as far as the room allows: a hard-disc Monte Carlo from the regular array refuses every move that brings two centres closer than σ. Here the room between neighbours is s − σ = {room:.3} mm, and the closest pair on either plate of the replicas' cells is {closest} mm apart (fig. 2).",
            N = s.particles,
            sigma_mm = 1e3 * sigma,
            lz_mm = 1e3 * lz,
            n_w = s.wall_spheres_per_side(),
            n_w2 = s.wall_spheres_per_side().pow(2),
            least = 1e3 * per_side * sigma,
            lx_mm = 1e3 * lx,
            nominal = n * v / (lx * lx * (lz - sigma)),
            phi = n * v / (lx * lx * lz),
            room = 1e3 * (lx / per_side - sigma),
            closest = replicas(r)
                .iter()
                .filter_map(|(_, run)| run.summary.scene.wall_min_distance)
                .map(|d| fixed(1e3 * d, 5))
                .collect::<Vec<_>>()
                .join(", "),
        ),
    );
    let plate = |top: bool| -> Vec<(f64, f64)> {
        let walls = run.final_state.walls.iter().filter(|(c, _)| (c.z > 0.0) == top);
        walls.map(|(c, _)| ((c.x / lx).rem_euclid(1.0), (c.y / lx).rem_euclid(1.0))).collect()
    };
    let closest = run.summary.scene.wall_min_distance.unwrap_or(f64::NAN);
    r.figure(
        "fig2.png",
        format!(
            "Fig. 2(b–c): the hemisphere centres of the bottom and the top plate of `order-r1` (X* = X/Lx, Y* = Y/Lx), at the end of the run (the plates have moved by ±U t). Closest pair on either plate: {} mm (σ = {} mm).",
            fixed(1e3 * closest, 5),
            1e3 * sigma
        ),
        2,
        &[
            Panel::plot("(b) bottom plate", "X*", "Y*", vec![Series::new("", PALETTE[1], Mark::Dots, plate(false))]),
            Panel::plot("(c) top plate", "X*", "Y*", vec![Series::new("", PALETTE[0], Mark::Dots, plate(true))]),
        ],
    )
}

/// Where each ordering run's crystal formed, how thick and how ordered it is.
pub(super) fn start(r: &mut Report) -> Result<(), StudyError> {
    let runs = replicas(r);
    if runs.is_empty() {
        return Ok(());
    }
    table(r, &runs);
    claims(r, &runs);
    figure(r, &runs)
}

/// Where each ordering run's crystal formed: the replicas, then the runs that
/// differ from them in e0, Lx or the density.
fn table(r: &mut Report, runs: &[(String, &Run)]) {
    let mut others: Vec<(String, &Run, String)> =
        runs.iter().map(|(name, run)| (name.clone(), *run, format!("seed {}", run.spec.run.seed))).collect();
    if let Some(run) = r.run("order-e0.84") {
        others.push(("order-e0.84".into(), run, "e0 0.84".into()));
    }
    for lx in LENGTHS_MM {
        let name = format!("order-lx{lx:.1}");
        if let Some(run) = r.run(&name) {
            others.push((name, run, format!("Lx = {lx:.1} mm")));
        }
    }
    if let Some(run) = r.run("order-dense") {
        others.push(("order-dense".into(), run, "φ 0.568 over the gap, 19² hemispheres".into()));
    }
    let rows = others.iter().map(|(name, run, what)| crystal_row(name, run, what)).collect();
    r.table(
        "The start: where each ordering run's crystal formed",
        "Each run: smooth spheres, γ = 4 s⁻¹, t* = 150 from random (the paper's route to its start). The crystal is the largest band of the gap in which at least half of the centres within σ of every height are solid-like (ten Wolde–Frenkel: q6·q6 > 0.9 with at least 7 neighbours closer than 1.2 σ); its slab runs from its lowest to its highest solid-like centre. The local columns are the mean of each centre's own q6 over its bonds and the shares whose (q4, q6) lie within 0.05 of fcc's (0.191, 0.575) or hcp's (0.097, 0.485). Q6 is over the bonds (< 1.2 σ) whose midpoints lie in the slab, at the end of the run. The paper measured its crystal in 0.01 ≤ Z* ≤ 0.2; our crystals sit where the run put them, so each is measured in its own slab (mirrored, for a crystal at the bottom, by the sign of Z*), and Q6 in the paper's slab is beside it.",
        &["run", "what differs", "Lx mm", "crystal at", "slab Z*", "thickness σ", "centres in it", "solid-like share", "Q6 of the slab", "local q6 / fcc-like / hcp-like", "solid-like share of all", "Q6 in 0.01 ≤ Z* ≤ 0.2"],
        rows,
    );
}

/// One ordering run's crystal, as the table shows it.
fn crystal_row(name: &str, run: &Run, what: &str) -> Vec<String> {
    let sigma = run.spec.scene.diameter;
    let lx = run.summary.scene.lx;
    let paper_slab = slab_q6(&run.final_state, sigma, [0.01, 0.2]).0;
    let mut row = vec![name.to_string(), what.to_string(), fixed(1e3 * lx, 2)];
    match crystal_of(run) {
        Some(c) => {
            let local = structure(&run.final_state, sigma, c.z_star);
            row.extend([
                c.side.name().to_string(),
                format!("{} to {}", fixed(c.z_star[0], 3), fixed(c.z_star[1], 3)),
                fixed((c.z_star[1] - c.z_star[0]) * lx / sigma, 2),
                c.particles.to_string(),
                fixed(c.solid_share, 3),
                fixed(c.q6.unwrap_or(f64::NAN), 4),
                format!("{} / {:.0} % / {:.0} %", fixed(local.q6, 3), 100.0 * local.fcc_like, 100.0 * local.hcp_like),
                fixed(c.solid_overall, 3),
            ])
        }
        None => row.extend([
            "none".to_string(),
            "–".into(),
            "–".into(),
            "–".into(),
            "–".into(),
            "–".into(),
            "–".into(),
            "–".into(),
        ]),
    }
    row.push(fixed(paper_slab.unwrap_or(f64::NAN), 4));
    row
}

/// The paper's statements of its start, over the replicas.
fn claims(r: &mut Report, runs: &[(String, &Run)]) {
    let crystals: Vec<Option<Crystal>> = runs.iter().map(|(_, run)| crystal_of(run)).collect();
    let measured = format!("{} replicas, each in its own crystal's slab, at t* = 150", runs.len());
    let q6s: Vec<f64> = crystals.iter().flatten().filter_map(|c| c.q6).collect();
    r.claim(Claim::new(
        "sec. 3.1",
        "Q6 of the ordered region at the start",
        statements::START_Q6,
        Measure::over(&q6s).map_or(Ours::Missing("no crystal".into()), Ours::Number),
        measured.clone(),
    ));
    let sides: Vec<String> = crystals
        .iter()
        .map(|c| match c.as_ref().map(|c| c.side) {
            Some(Side::Top | Side::Bottom) => "one plate".to_string(),
            Some(side) => side.name().to_string(),
            None => "none".to_string(),
        })
        .collect();
    r.claim(Claim::new(
        "sec. 3.1, fig. 2a",
        "the ordered solid forms at the upper or the lower plate, beside a quasi-fluid (not through the whole gap)",
        statements::START_ONE_PLATE,
        Ours::Outcomes(sides),
        format!(
            "{} replicas: {}",
            runs.len(),
            crystals.iter().map(|c| c.as_ref().map_or("none", |c| c.side.name())).collect::<Vec<_>>().join(", ")
        ),
    ));
    let thickness: Vec<f64> = crystals.iter().flatten().map(|c| c.z_star[1] - c.z_star[0]).collect();
    r.claim(Claim::new(
        "sec. 3.1, fig. 3",
        "extent of the ordered region in Z* (0.01 ≤ Z* ≤ 0.2)",
        statements::START_EXTENT,
        Measure::over(&thickness).map_or(Ours::Missing("no crystal".into()), Ours::Number),
        format!("{measured}; from its lowest to its highest layer of centres (tolerance: one layer, 0.04)"),
    ));
    let outside: Vec<f64> = runs
        .iter()
        .zip(&crystals)
        .filter_map(|((_, run), c)| {
            let c = c.as_ref()?;
            let n = run.final_state.positions.len() as f64;
            // solid-like centres outside the band over the centres outside it
            Some((c.solid_overall * n - c.solid_share * c.particles as f64) / (n - c.particles as f64))
        })
        .collect();
    r.claim(Claim::new(
        "sec. 3.1",
        "beside the solid, a quasi-fluid: solid-like share of the centres outside the crystal",
        statements::START_FLUID,
        Measure::over(&outside).map_or(Ours::Missing("no crystal".into()), Ours::Number),
        measured,
    ));
}

/// Fig. 3 from the first replica.
fn figure(r: &mut Report, runs: &[(String, &Run)]) -> Result<(), StudyError> {
    let (name, order) = &runs[0];
    let state = &order.final_state;
    let sigma_star = order.spec.scene.diameter / order.summary.scene.lx;
    let end = order.q6.last().map_or(0.0, |q| q.t_star);
    let layers = by_layers(&order.profile_at(end), sigma_star);
    let curves = [("t* = 150 (the start)", layers)];
    let q6_runs: Vec<Series> = runs
        .iter()
        .enumerate()
        .map(|(k, (n, run))| Series::new(n.clone(), PALETTE[k % PALETTE.len()], Mark::Line, q6_series(run)))
        .collect();
    let plateaus: Vec<String> =
        runs.iter().map(|(n, run)| format!("{n} {}", q6_plateau(run).map_or("–".into(), |p| fixed(p.0, 3)))).collect();
    r.figure(
        "fig3.png",
        format!(
            "Fig. 3: the start, the final state of `{name}` (smooth e0 0.93, γ = 4 s⁻¹, t* = 150 from random): (a) its Y*–Z* projection, (b) solid fraction, (c) V*x, (d) Q6 and (e) the solid-like share by the layers the particles make (after Loose and Ciccotti: layers end at the minima of the centres' density, not at fixed 1 mm bins that alias with σ), (f) Q6 in the paper's slab 0.01 ≤ Z* ≤ 0.2 during each ordering run (plateaus over the second half: {}).",
            plateaus.join(", ")
        ),
        3,
        &[
            projection_panel(state, "(a) projection onto Y*–Z*"),
            profile_panel("(b) solid fraction by layer", "solid fraction", |r| Some(r.solid_fraction), &curves),
            profile_panel("(c) streamwise velocity by layer", "V*x", |r| r.vx_star, &curves),
            profile_panel("(d) Q6 by layer", "Q6", |r| r.q6, &curves),
            profile_panel("(e) solid-like share by layer", "solid-like share", |r| r.solid_like, &curves),
            Panel::plot("(f) ordering runs: Q6 in 0.01 ≤ Z* ≤ 0.2", "t*", "Q6", q6_runs),
        ],
    )
}
