//! Writes an outcome as `summary.json`, `energy.csv`, `temperature.csv` and
//! `final_state.xyz`.

use std::fmt::Write as _;
use std::fs;
use std::io;
use std::path::Path;

use crate::job::{FinalState, Outcome};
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

/// Writes every result file of `outcome` into `dir` (created if needed).
pub fn write(dir: &Path, outcome: &Outcome) -> io::Result<()> {
    fs::create_dir_all(dir)?;
    let mut energy = String::from("t,translational,rotational,dissipated,plate_work\n");
    let mut temperature = String::from("t,t_translational,t_rotational,collisions\n");
    for r in &outcome.series {
        let _ = writeln!(
            energy,
            "{:e},{:e},{:e},{:e},{:e}",
            r.t, r.translational, r.rotational, r.dissipated, r.plate_work
        );
        let _ = writeln!(temperature, "{:e},{:e},{:e},{}", r.t, r.t_translational, r.t_rotational, r.collisions);
    }
    write_atomic(dir, "energy.csv", energy.as_bytes())?;
    if outcome.summary.scene.kind != SceneKind::Couette {
        write_atomic(dir, "temperature.csv", temperature.as_bytes())?;
    }
    write_atomic(dir, "final_state.xyz", extended_xyz(&outcome.final_state).as_bytes())?;
    // the summary last: its presence means every other file is complete
    let summary = serde_json::to_vec_pretty(&outcome.summary).map_err(io::Error::other)?;
    write_atomic(dir, "summary.json", &summary)
}

/// Extended XYZ: positions, velocities and spins per particle; species `G` (grain).
pub fn extended_xyz(s: &FinalState) -> String {
    let [lx, ly, lz] = s.lengths;
    let mut out = String::new();
    let _ = writeln!(out, "{}", s.positions.len());
    let _ = writeln!(
        out,
        "Lattice=\"{lx:e} 0 0 0 {ly:e} 0 0 0 {lz:e}\" Properties=species:S:1:pos:R:3:velo:R:3:omega:R:3 pbc=\"T T T\""
    );
    for (i, (r, v)) in s.positions.iter().zip(&s.velocities).enumerate() {
        let w = s.spins.get(i).copied().unwrap_or_default();
        let _ = writeln!(
            out,
            "G {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e}",
            r.x, r.y, r.z, v.x, v.y, v.z, w.x, w.y, w.z
        );
    }
    out
}

/// High-water mark of the resident memory of this process (Linux), bytes.
pub fn peak_memory_bytes() -> Option<u64> {
    let status = fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}
