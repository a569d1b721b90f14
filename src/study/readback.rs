//! A finished Couette run read back from its result files: what a user has, and all
//! a report needs.

use std::path::Path;

use super::StudyError;
use crate::job::{ProfileRow, Q6Row};
use crate::observe::wall_stress::StressRow;
use crate::results;
use crate::scene::Snapshot;
use crate::spec::JobSpec;

/// The files of one run.
#[derive(Clone, Debug)]
pub struct Run {
    pub spec: JobSpec,
    pub summary: crate::job::Summary,
    pub stress: Vec<StressRow>,
    /// `stress_transducer.csv`, when the run had transducers
    pub transducer: Vec<StressRow>,
    pub q6: Vec<Q6Row>,
    pub profiles: Vec<ProfileRow>,
    /// (τ/τm, density)
    pub free_times: Vec<(f64, f64)>,
    /// (t, potential energy), J
    pub potential: Vec<(f64, f64)>,
    pub final_state: Snapshot,
}

impl Run {
    /// Start of the averaging window (the second half of the run), s.
    pub fn window_start(&self) -> f64 {
        self.summary.averaging.from_t
    }

    /// The stress rows of the averaging window.
    pub fn window_stress(&self) -> Vec<StressRow> {
        let from = self.window_start();
        self.stress.iter().filter(|r| r.t >= from).copied().collect()
    }

    /// Q6 values from `from_t_star` on.
    pub fn q6_from(&self, from_t_star: f64) -> Vec<f64> {
        self.q6.iter().filter(|r| r.t_star >= from_t_star).filter_map(|r| r.q6).collect()
    }

    /// The profile snapshot taken nearest `t_star`.
    pub fn profile_at(&self, t_star: f64) -> Vec<ProfileRow> {
        let nearest =
            self.profiles.iter().map(|r| r.t_star).min_by(|a, b| (a - t_star).abs().total_cmp(&(b - t_star).abs()));
        self.profiles.iter().filter(|r| Some(r.t_star) == nearest).copied().collect()
    }

    /// The profiles averaged over the snapshots from `from_t_star` on (velocity and
    /// Q6 over the snapshots that have them), as the run averages its own.
    pub fn profile_mean(&self, from_t_star: f64) -> Vec<ProfileRow> {
        crate::job::mean_profile(&self.profiles, from_t_star, self.spec.observe.profiles.bins as usize)
    }
}

/// A CSV table of numbers: its header and rows, an empty field as none.
struct Table {
    header: Vec<String>,
    rows: Vec<Vec<Option<f64>>>,
}

impl Table {
    fn parse(text: &str) -> Result<Table, String> {
        let mut lines = text.lines();
        let header: Vec<String> = lines.next().ok_or("empty file")?.split(',').map(str::to_string).collect();
        let rows = lines
            .enumerate()
            .map(|(k, line)| {
                line.split(',')
                    .map(|x| if x.is_empty() { Ok(None) } else { x.parse().map(Some) })
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|e| format!("line {}: {e}", k + 2))
            })
            .collect::<Result<_, _>>()?;
        Ok(Table { header, rows })
    }

    /// Each row as the named columns; a column the file lacks (written by an
    /// earlier version) reads as empty.
    fn select<const N: usize>(&self, names: [&str; N]) -> Result<Vec<[Option<f64>; N]>, String> {
        let index = names.map(|n| self.header.iter().position(|h| h == n));
        if index.iter().all(Option::is_none) {
            return Err(format!("none of the columns {names:?}"));
        }
        Ok(self.rows.iter().map(|row| index.map(|c| c.and_then(|c| row.get(c).copied().flatten()))).collect())
    }
}

fn read(dir: &Path, name: &str) -> Result<String, StudyError> {
    let path = dir.join(name);
    super::read_series(&path).map_err(|source| StudyError::Io { path, source })
}

/// The Q6 series of the run in `dir` (`q6.csv`, or its gzipped copy).
pub fn read_q6(dir: &Path) -> Result<Vec<Q6Row>, StudyError> {
    let bad = |message: String| StudyError::Files { path: dir.join("q6.csv"), message };
    Ok(Table::parse(&read(dir, "q6.csv")?)
        .and_then(|t| t.select(results::q6_columns()))
        .map_err(bad)?
        .into_iter()
        .map(|[t_star, q6, bonds, random_reference, solid_like]| Q6Row {
            t_star: t_star.unwrap_or(f64::NAN),
            q6,
            bonds: bonds.unwrap_or(0.0) as u64,
            random_reference,
            solid_like,
        })
        .collect())
}

/// Reads the result files of the Couette run in `dir`.
pub fn read_run(dir: &Path) -> Result<Run, StudyError> {
    let bad = |name: &str, message: String| StudyError::Files { path: dir.join(name), message };
    let table = |name: &str| -> Result<Table, StudyError> { Table::parse(&read(dir, name)?).map_err(|m| bad(name, m)) };
    let spec = JobSpec::from_json(&read(dir, "spec.json")?).map_err(|e| bad("spec.json", e.to_string()))?;
    let summary: crate::job::Summary =
        serde_json::from_str(&read(dir, "summary.json")?).map_err(|e| bad("summary.json", e.to_string()))?;
    let value = |x: Option<f64>| x.unwrap_or(f64::NAN);
    // from the reduced columns only, which the packed copy keeps
    // (study::PACKED_STRESS_COLUMNS), so that a run reads the same from either: the
    // time and stresses follow from the run's units, to within a rounding
    let units = crate::scene::Units::of(&summary.scene, spec.scene.density);
    let stress_unit = units.stress;
    let stress_rows = |name: &str| -> Result<Vec<StressRow>, StudyError> {
        Ok(table(name)?
            .select(super::PACKED_STRESS_COLUMNS)
            .map_err(|m| bad(name, m))?
            .into_iter()
            .map(|[t_star, p_star_top, p_star_bottom]| {
                let (t_star, top, bottom) = (value(t_star), value(p_star_top), value(p_star_bottom));
                StressRow {
                    t: units.time(t_star),
                    t_star,
                    p_top: top * stress_unit,
                    p_bottom: bottom * stress_unit,
                    p_star_top: top,
                    p_star_bottom: bottom,
                }
            })
            .collect())
    };
    let stress = stress_rows("stress.csv")?;
    let transducer = if super::has_series(dir, "stress_transducer.csv") {
        stress_rows("stress_transducer.csv")?
    } else {
        Vec::new()
    };
    let q6 = read_q6(dir)?;
    let profiles = table("profiles.csv")?
        .select(results::profile_columns())
        .map_err(|m| bad("profiles.csv", m))?
        .into_iter()
        .map(|[t_star, z_star, solid_fraction, vx_star, q6, temperature_star, solid_like, centres]| ProfileRow {
            t_star: value(t_star),
            z_star: value(z_star),
            solid_fraction: value(solid_fraction),
            vx_star,
            temperature_star,
            q6,
            solid_like,
            centres: centres.unwrap_or(0.0),
        })
        .collect();
    let free_times = table("free_times.csv")?
        .select(results::free_time_columns())
        .map_err(|m| bad("free_times.csv", m))?
        .into_iter()
        .map(|[x, d]| (value(x), value(d)))
        .collect();
    let potential = table("energy.csv")?
        .select(["t", "potential"])
        .map_err(|m| bad("energy.csv", m))?
        .into_iter()
        .map(|[t, u]| (value(t), value(u)))
        .collect();
    let final_state =
        results::read_extended_xyz(&read(dir, "final_state.xyz")?).map_err(|m| bad("final_state.xyz", m))?;
    Ok(Run { spec, summary, stress, transducer, q6, profiles, free_times, potential, final_state })
}
