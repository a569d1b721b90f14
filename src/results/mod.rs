//! Writes an outcome as the result files of DESIGN.md section 8 (`summary.json`,
//! the series as CSV and Parquet, the final state as extended XYZ and LAMMPS dump),
//! each written whole to a temporary name and renamed into place, so a reader never
//! sees half a file; and reads them back typed.

pub mod export;
pub mod figures;

use std::fmt::Write as _;
use std::fs;
use std::io;
use std::path::Path;

use crate::job::{Outcome, ProfileRow, Q6Row};
use crate::observe::wall_stress::StressRow;
use crate::physics::Vec3;
use crate::scene::Snapshot;
use crate::spec::SceneKind;
use figures::{couette_figures, pooled_max, pooling_blocks, scalogram_png};

/// Writes `contents` to `dir/name` atomically (temporary file, fsync, rename). The
/// temporary name is this writer's own (process and count), so two writers of one
/// name never write into each other's file; the last rename wins, whole.
pub fn write_atomic(dir: &Path, name: &str, contents: &[u8]) -> io::Result<()> {
    use std::io::Write;
    use std::sync::atomic::{AtomicU64, Ordering};
    static WRITES: AtomicU64 = AtomicU64::new(0);
    let k = WRITES.fetch_add(1, Ordering::Relaxed);
    let tmp = dir.join(format!(".{name}.{}.{k}.tmp", std::process::id()));
    let written = fs::File::create(&tmp).and_then(|mut f| {
        f.write_all(contents)?;
        f.sync_all()
    });
    // a failed write (a full disk, say) leaves no temporary file behind
    written.and_then(|()| fs::rename(&tmp, dir.join(name))).inspect_err(|_| {
        let _ = fs::remove_file(&tmp);
    })
}

/// One cell of a table.
enum Cell {
    Real(f64),
    /// empty in CSV when absent (NaN in Parquet)
    Maybe(Option<f64>),
    Count(u64),
    Name(&'static str),
}

impl Cell {
    fn write(&self, out: &mut String) {
        let _ = match self {
            Cell::Real(x) | Cell::Maybe(Some(x)) => write!(out, "{x:e}"),
            Cell::Maybe(None) => Ok(()),
            Cell::Count(n) => write!(out, "{n}"),
            Cell::Name(s) => write!(out, "{s}"),
        };
    }

    fn number(&self) -> f64 {
        match self {
            Cell::Real(x) | Cell::Maybe(Some(x)) => *x,
            Cell::Count(n) => *n as f64,
            Cell::Maybe(None) | Cell::Name(_) => f64::NAN,
        }
    }
}

/// A named column of a table and how to read its cell off a row: the header and
/// the values come from one list.
type Column<T> = (&'static str, fn(&T) -> Cell);

/// CSV text: the header line, then one line per row.
fn csv<T>(rows: &[T], columns: &[Column<T>]) -> String {
    let header: Vec<&str> = columns.iter().map(|(name, _)| *name).collect();
    let mut out = String::with_capacity(64 * (rows.len() + 1));
    out.push_str(&header.join(","));
    out.push('\n');
    for row in rows {
        for (k, (_, cell)) in columns.iter().enumerate() {
            if k > 0 {
                out.push(',');
            }
            cell(row).write(&mut out);
        }
        out.push('\n');
    }
    out
}

fn write_csv<T>(dir: &Path, name: &str, rows: &[T], columns: &[Column<T>]) -> io::Result<()> {
    write_atomic(dir, name, csv(rows, columns).as_bytes())
}

/// A table of numbers written twice from one list of columns: `{stem}.csv` for
/// pandas and spreadsheets, `{stem}.parquet` for long runs.
fn write_table<T>(dir: &Path, stem: &str, rows: &[T], columns: &[Column<T>]) -> io::Result<()> {
    write_csv(dir, &format!("{stem}.csv"), rows, columns)?;
    let table: Vec<(&str, Vec<f64>)> =
        columns.iter().map(|(name, cell)| (*name, rows.iter().map(|r| cell(r).number()).collect())).collect();
    write_atomic(dir, &format!("{stem}.parquet"), &export::parquet_table(&table).map_err(io::Error::other)?)
}

/// Writes a finished run: its peak memory into the summary, then every file.
pub fn write_run(dir: &Path, outcome: &mut Outcome) -> io::Result<()> {
    outcome.summary.peak_memory_bytes = peak_memory_bytes();
    write(dir, outcome)
}

/// The `summary.json` of the run in `dir`, typed: what `write_run` wrote, read back.
pub fn read_summary(dir: &Path) -> Result<crate::job::Summary, String> {
    let file = dir.join("summary.json");
    let text = fs::read_to_string(&file).map_err(|e| format!("cannot read {}: {e}", file.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", file.display()))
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
            ("t", |r| Cell::Real(r.t)),
            ("translational", |r| Cell::Real(r.translational)),
            ("rotational", |r| Cell::Real(r.rotational)),
            ("dissipated", |r| Cell::Real(r.dissipated)),
            ("plate_work", |r| Cell::Real(r.plate_work)),
            ("potential", |r| Cell::Real(r.potential)),
        ],
    )?;
    write_csv(
        dir,
        "temperature.csv",
        &outcome.series,
        &[
            ("t", |r| Cell::Real(r.t)),
            ("t_translational", |r| Cell::Real(r.t_translational)),
            ("t_rotational", |r| Cell::Real(r.t_rotational)),
            ("collisions", |r| Cell::Count(r.collisions)),
        ],
    )?;
    write_csv(dir, "free_times.csv", &outcome.free_times, &FREE_TIME_COLUMNS)?;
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
    ("t", |r| Cell::Real(r.t)),
    ("t_star", |r| Cell::Real(r.t_star)),
    ("p_top", |r| Cell::Real(r.p_top)),
    ("p_bottom", |r| Cell::Real(r.p_bottom)),
    ("p_star_top", |r| Cell::Real(r.p_star_top)),
    ("p_star_bottom", |r| Cell::Real(r.p_star_bottom)),
];

/// The columns of `q6.csv`.
const Q6_COLUMNS: [Column<Q6Row>; 5] = [
    ("t_star", |r| Cell::Real(r.t_star)),
    ("q6", |r| Cell::Maybe(r.q6)),
    ("bonds", |r| Cell::Count(r.bonds)),
    ("random_reference", |r| Cell::Maybe(r.random_reference)),
    ("solid_like", |r| Cell::Maybe(r.solid_like)),
];

/// The columns of `free_times.csv`: τ over the mean free time, and its density.
const FREE_TIME_COLUMNS: [Column<(f64, f64)>; 2] =
    [("tau_over_mean", |(x, _)| Cell::Real(*x)), ("density", |(_, d)| Cell::Real(*d))];

/// The columns of `profiles.csv` (and, after its `t_star`, of `profiles_mean.csv`).
const PROFILE_COLUMNS: [Column<ProfileRow>; 8] = [
    ("t_star", |r| Cell::Real(r.t_star)),
    ("z_star", |r| Cell::Real(r.z_star)),
    ("solid_fraction", |r| Cell::Real(r.solid_fraction)),
    ("vx_star", |r| Cell::Maybe(r.vx_star)),
    ("q6", |r| Cell::Maybe(r.q6)),
    ("temperature_star", |r| Cell::Maybe(r.temperature_star)),
    ("solid_like", |r| Cell::Maybe(r.solid_like)),
    ("centres", |r| Cell::Real(r.centres)),
];

/// The names of the columns of `q6.csv`, `profiles.csv` and `free_times.csv`, for
/// their readers: the writers' own.
pub fn q6_columns() -> [&'static str; 5] {
    Q6_COLUMNS.map(|c| c.0)
}

pub fn profile_columns() -> [&'static str; 8] {
    PROFILE_COLUMNS.map(|c| c.0)
}

/// A profile row's values in the order of `profile_columns` (none where the CSV's
/// cell is empty), for the live stream.
pub fn profile_values(row: &ProfileRow) -> [Option<f64>; 8] {
    PROFILE_COLUMNS.map(|(_, value)| match value(row) {
        Cell::Real(x) => Some(x),
        Cell::Maybe(x) => x,
        Cell::Count(n) => Some(n as f64),
        Cell::Name(_) => None,
    })
}

pub fn free_time_columns() -> [&'static str; 2] {
    FREE_TIME_COLUMNS.map(|c| c.0)
}

fn write_couette(dir: &Path, outcome: &Outcome) -> io::Result<()> {
    write_table(dir, "stress", &outcome.stress, &STRESS_COLUMNS)?;
    if !outcome.transducer.is_empty() {
        write_table(dir, "stress_transducer", &outcome.transducer, &STRESS_COLUMNS)?;
    }
    write_csv(dir, "q6.csv", &outcome.q6, &Q6_COLUMNS)?;
    write_csv(dir, "profiles.csv", &outcome.profiles, &PROFILE_COLUMNS)?;
    write_csv(dir, "profiles_mean.csv", &outcome.profile_mean, &PROFILE_COLUMNS[1..])?;
    let Some(a) = &outcome.stress_analysis else { return Ok(()) };
    let mut pdf_rows = Vec::new();
    for (plate, rows) in ["top", "bottom"].into_iter().zip(&a.pdf) {
        pdf_rows.extend(rows.iter().map(|&(p, d)| (plate, p, d)));
    }
    write_csv(
        dir,
        "stress_pdf.csv",
        &pdf_rows,
        &[("plate", |r| Cell::Name(r.0)), ("p_star", |r| Cell::Real(r.1)), ("density", |r| Cell::Real(r.2))],
    )?;
    write_csv(
        dir,
        "spectrum.csv",
        &a.spectrum,
        &[("f_star", |r| Cell::Real(r.0)), ("power_top", |r| Cell::Real(r.1)), ("power_bottom", |r| Cell::Real(r.2))],
    )?;
    // |C(a, b)| of the top plate, one row per (t*, scale), on at most
    // WAVELET_CSV_TIMES times (max-pooled as in the PNG: a long run would otherwise
    // write hundreds of MB)
    let t_star = &a.wavelet_t_star;
    let blocks = pooling_blocks(t_star.len(), WAVELET_CSV_TIMES);
    let mut cells = Vec::with_capacity(blocks.len() * a.wavelet_scales.len());
    for (row, &scale) in a.wavelet.iter().zip(&a.wavelet_scales) {
        cells.extend(blocks.iter().map(|b| (t_star[b.start], scale, pooled_max(row, b.clone()))));
    }
    let ridge: Vec<(f64, f64)> = t_star.iter().copied().zip(a.ridge.iter().copied()).collect();
    write_csv(dir, "wavelet_ridge.csv", &ridge, &[("t_star", |r| Cell::Real(r.0)), ("scale", |r| Cell::Real(r.1))])?;
    write_csv(
        dir,
        "wavelet.csv",
        &cells,
        &[("t_star", |r| Cell::Real(r.0)), ("scale", |r| Cell::Real(r.1)), ("modulus", |r| Cell::Real(r.2))],
    )?;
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
