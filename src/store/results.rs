//! Writes an outcome as the result files of DESIGN.md section 8 (`summary.json`,
//! the series as CSV and Parquet, the final state as extended XYZ and LAMMPS dump).

use std::fmt::Write as _;
use std::fs;
use std::io;
use std::path::Path;

use super::export;
use super::figures::{couette_figures, pooled_max, pooling_blocks, scalogram_png};
use crate::job::Outcome;
use crate::observe::wall_stress::StressRow;
use crate::physics::Vec3;
use crate::scene::Snapshot;
use crate::spec::SceneKind;

/// Writes `contents` to `dir/name` atomically (temporary file, fsync, rename).
pub fn write_atomic(dir: &Path, name: &str, contents: &[u8]) -> io::Result<()> {
    use std::io::Write;
    let tmp = dir.join(format!(".{name}.tmp"));
    let mut f = fs::File::create(&tmp)?;
    f.write_all(contents)?;
    f.sync_all()?;
    fs::rename(&tmp, dir.join(name))
}

/// CSV text: a header line, then one line per row.
fn csv<T>(header: &str, rows: &[T], line: impl Fn(&mut String, &T)) -> String {
    let mut out = String::with_capacity(header.len() + 64 * rows.len());
    out.push_str(header);
    out.push('\n');
    for r in rows {
        line(&mut out, r);
        out.push('\n');
    }
    out
}

/// A named column of a table and how to read it off a row.
type Column<T> = (&'static str, fn(&T) -> f64);

/// A table of numbers written twice from one list of columns: `{stem}.csv` for
/// pandas and spreadsheets, `{stem}.parquet` for long runs.
fn write_table<T>(dir: &Path, stem: &str, rows: &[T], columns: &[Column<T>]) -> io::Result<()> {
    let header: Vec<&str> = columns.iter().map(|(name, _)| *name).collect();
    let text = csv(&header.join(","), rows, |o, row| {
        for (k, (_, value)) in columns.iter().enumerate() {
            let _ = write!(o, "{}{:e}", if k == 0 { "" } else { "," }, value(row));
        }
    });
    write_atomic(dir, &format!("{stem}.csv"), text.as_bytes())?;
    let table: Vec<(&str, Vec<f64>)> =
        columns.iter().map(|(name, value)| (*name, rows.iter().map(value).collect())).collect();
    write_atomic(dir, &format!("{stem}.parquet"), &export::parquet_table(&table).map_err(io::Error::other)?)
}

/// An optional number as a CSV field (empty when absent).
fn opt(x: Option<f64>) -> String {
    x.map_or(String::new(), |x| format!("{x:e}"))
}

/// Writes a finished run: its peak memory into the summary, then every file.
pub fn write_run(dir: &Path, outcome: &mut Outcome) -> io::Result<()> {
    outcome.summary.peak_memory_bytes = peak_memory_bytes();
    write(dir, outcome)
}

/// A state to restart from: a `final_state.xyz`, its errors naming the file.
pub fn read_state(file: &Path) -> Result<Snapshot, String> {
    let text = fs::read_to_string(file).map_err(|e| format!("cannot read {}: {e}", file.display()))?;
    read_extended_xyz(&text).map_err(|e| format!("{}: {e}", file.display()))
}

/// Writes every result file of `outcome` into `dir` (created if needed).
pub fn write(dir: &Path, outcome: &Outcome) -> io::Result<()> {
    fs::create_dir_all(dir)?;
    write_table(
        dir,
        "energy",
        &outcome.series,
        &[
            ("t", |r| r.t),
            ("translational", |r| r.translational),
            ("rotational", |r| r.rotational),
            ("dissipated", |r| r.dissipated),
            ("plate_work", |r| r.plate_work),
            ("potential", |r| r.potential),
        ],
    )?;
    let temperature = csv("t,t_translational,t_rotational,collisions", &outcome.series, |o, r| {
        let _ = write!(o, "{:e},{:e},{:e},{}", r.t, r.t_translational, r.t_rotational, r.collisions);
    });
    write_atomic(dir, "temperature.csv", temperature.as_bytes())?;
    let free = csv("tau_over_mean,density", &outcome.free_times, |o, (x, d)| {
        let _ = write!(o, "{x:e},{d:e}");
    });
    write_atomic(dir, "free_times.csv", free.as_bytes())?;
    if outcome.summary.scene.kind == SceneKind::Couette {
        write_couette(dir, outcome)?;
        for (name, png) in couette_figures(outcome).map_err(io::Error::other)? {
            write_atomic(dir, name, &png)?;
        }
    }
    write_atomic(dir, "final_state.xyz", extended_xyz(&outcome.final_state).as_bytes())?;
    let s = &outcome.summary;
    let dump = export::lammps_dump(&outcome.final_state, s.scene.diameter, s.events);
    write_atomic(dir, "final_state.lammpstrj", dump.as_bytes())?;
    // the summary last: its presence means every other file is complete
    let summary = serde_json::to_vec_pretty(&outcome.summary).map_err(io::Error::other)?;
    write_atomic(dir, "summary.json", &summary)
}

/// The columns of `stress.csv` (and of the transducers' series).
const STRESS_COLUMNS: [Column<StressRow>; 6] = [
    ("t", |r| r.t),
    ("t_star", |r| r.t_star),
    ("p_top", |r| r.p_top),
    ("p_bottom", |r| r.p_bottom),
    ("p_star_top", |r| r.p_star_top),
    ("p_star_bottom", |r| r.p_star_bottom),
];

fn write_couette(dir: &Path, outcome: &Outcome) -> io::Result<()> {
    write_table(dir, "stress", &outcome.stress, &STRESS_COLUMNS)?;
    if !outcome.transducer.is_empty() {
        write_table(dir, "stress_transducer", &outcome.transducer, &STRESS_COLUMNS)?;
    }
    let q6 = csv("t_star,q6,bonds,random_reference", &outcome.q6, |o, r| {
        let _ = write!(o, "{:e},{},{},{}", r.t_star, opt(r.q6), r.bonds, opt(r.random_reference));
    });
    write_atomic(dir, "q6.csv", q6.as_bytes())?;
    let profiles = csv("t_star,z_star,solid_fraction,vx_star,q6,temperature_star", &outcome.profiles, |o, r| {
        let (z, phi, vx, q6, temperature) =
            (r.z_star, r.solid_fraction, opt(r.vx_star), opt(r.q6), opt(r.temperature_star));
        let _ = write!(o, "{:e},{z:e},{phi:e},{vx},{q6},{temperature}", r.t_star);
    });
    write_atomic(dir, "profiles.csv", profiles.as_bytes())?;
    let mean = csv("z_star,solid_fraction,vx_star,q6,temperature_star", &outcome.profile_mean, |o, r| {
        let (z, phi, vx, q6, temperature) =
            (r.z_star, r.solid_fraction, opt(r.vx_star), opt(r.q6), opt(r.temperature_star));
        let _ = write!(o, "{z:e},{phi:e},{vx},{q6},{temperature}");
    });
    write_atomic(dir, "profiles_mean.csv", mean.as_bytes())?;
    let Some(a) = &outcome.stress_analysis else { return Ok(()) };
    let mut pdf_rows = Vec::new();
    for (plate, rows) in ["top", "bottom"].iter().zip(&a.pdf) {
        pdf_rows.extend(rows.iter().map(|(p, d)| (*plate, *p, *d)));
    }
    let pdf = csv("plate,p_star,density", &pdf_rows, |o, (plate, p, d)| {
        let _ = write!(o, "{plate},{p:e},{d:e}");
    });
    write_atomic(dir, "stress_pdf.csv", pdf.as_bytes())?;
    let spectrum = csv("f_star,power_top,power_bottom", &a.spectrum, |o, (f, top, bottom)| {
        let _ = write!(o, "{f:e},{top:e},{bottom:e}");
    });
    write_atomic(dir, "spectrum.csv", spectrum.as_bytes())?;
    // |C(a, b)| of the top plate, one row per (t*, scale), on at most
    // WAVELET_CSV_TIMES times (max-pooled as in the PNG: a long run would otherwise
    // write hundreds of MB)
    let t_star = &a.wavelet_t_star;
    let blocks = pooling_blocks(t_star.len(), WAVELET_CSV_TIMES);
    let mut cells = Vec::with_capacity(blocks.len() * a.wavelet_scales.len());
    for (row, &scale) in a.wavelet.iter().zip(&a.wavelet_scales) {
        cells.extend(blocks.iter().map(|b| (t_star[b.start], scale, pooled_max(row, b.clone()))));
    }
    let wavelet = csv("t_star,scale,modulus", &cells, |o, (t, a, m)| {
        let _ = write!(o, "{t:e},{a:e},{m:e}");
    });
    let ridge: Vec<(f64, f64)> = t_star.iter().copied().zip(a.ridge.iter().copied()).collect();
    let ridge = csv("t_star,scale", &ridge, |o, (t, a)| {
        let _ = write!(o, "{t:e},{a:e}");
    });
    write_atomic(dir, "wavelet_ridge.csv", ridge.as_bytes())?;
    write_atomic(dir, "wavelet.csv", wavelet.as_bytes())?;
    write_atomic(dir, "wavelet.png", &scalogram_png(&a.wavelet).map_err(io::Error::other)?)
}

/// Times of `wavelet.csv` at most.
const WAVELET_CSV_TIMES: usize = 2000;

/// Extended XYZ: positions, velocities and spins per particle; species `X` (grain:
/// ASE's dummy symbol, so ASE reads the file as well as OVITO does) and `W` (wall
/// hemispheres, velocities of their plate, no spin).
pub fn extended_xyz(s: &Snapshot) -> String {
    let [lx, ly, lz] = s.lengths;
    let mut out = String::new();
    let _ = writeln!(out, "{}", s.positions.len() + s.walls.len());
    let pbc = if s.walls.is_empty() { "T T T" } else { "T T F" };
    let _ = writeln!(
        out,
        "Lattice=\"{lx:e} 0 0 0 {ly:e} 0 0 0 {lz:e}\" Properties=species:S:1:pos:R:3:velo:R:3:omega:R:3 pbc=\"{pbc}\""
    );
    for (i, (r, v)) in s.positions.iter().zip(&s.velocities).enumerate() {
        let w = s.spins.get(i).copied().unwrap_or_default();
        let _ = writeln!(
            out,
            "X {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e}",
            r.x, r.y, r.z, v.x, v.y, v.z, w.x, w.y, w.z
        );
    }
    for (r, v) in &s.walls {
        let _ = writeln!(out, "W {:e} {:e} {:e} {:e} {:e} {:e} 0 0 0", r.x, r.y, r.z, v.x, v.y, v.z);
    }
    out
}

/// Reads `final_state.xyz` as written by `extended_xyz`: grains (`X`, or `G` as
/// stores written before this change name them) and wall
/// hemispheres (`W`). The message of an error names the line.
pub fn read_extended_xyz(text: &str) -> Result<Snapshot, String> {
    let mut lines = text.lines();
    let count: usize = lines.next().and_then(|l| l.trim().parse().ok()).ok_or("line 1: not a particle count")?;
    let header = lines.next().ok_or("line 2: missing")?;
    let lattice =
        header.split("Lattice=\"").nth(1).and_then(|rest| rest.split('"').next()).ok_or("line 2: no Lattice=\"…\"")?;
    let cell: Vec<f64> = lattice.split_whitespace().filter_map(|x| x.parse().ok()).collect();
    if cell.len() != 9 {
        return Err("line 2: Lattice needs 9 numbers".into());
    }
    let mut snapshot = Snapshot { lengths: [cell[0], cell[4], cell[8]], ..Snapshot::default() };
    for (k, line) in lines.enumerate().take(count) {
        let mut fields = line.split_whitespace();
        let species = fields.next().unwrap_or("");
        let numbers: Vec<f64> =
            fields.map(|x| x.parse::<f64>()).collect::<Result<_, _>>().map_err(|e| format!("line {}: {e}", k + 3))?;
        if numbers.len() != 9 || numbers.iter().any(|x| !x.is_finite()) {
            return Err(format!("line {}: expected 9 finite numbers after the species", k + 3));
        }
        let v = |i: usize| Vec3::new(numbers[i], numbers[i + 1], numbers[i + 2]);
        match species {
            "X" | "G" => {
                snapshot.positions.push(v(0));
                snapshot.velocities.push(v(3));
                snapshot.spins.push(v(6));
            }
            "W" => snapshot.walls.push((v(0), v(3))),
            other => return Err(format!("line {}: unknown species {other:?}", k + 3)),
        }
    }
    if snapshot.positions.len() + snapshot.walls.len() != count {
        return Err(format!("{count} particles announced, {} found", snapshot.positions.len() + snapshot.walls.len()));
    }
    Ok(snapshot)
}

/// High-water mark of the resident memory of this process (Linux), bytes.
pub fn peak_memory_bytes() -> Option<u64> {
    let status = fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}
