//! Formats that other tools read without glue: LAMMPS dump text for snapshots (OVITO,
//! ParaView, ASE) and Parquet for long series (pandas, pyarrow, polars).

use std::fmt::Write as _;
use std::sync::Arc;

use parquet::basic::{Compression, Repetition, Type as PhysicalType};
use parquet::data_type::DoubleType;
use parquet::errors::ParquetError;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;

use crate::scene::Snapshot;

/// A snapshot as one frame of a LAMMPS text dump: type 1 grains, type 2 wall
/// hemispheres (their plate's velocity, no spin), with velocities, spins and radii.
/// The box is periodic in x and y, and in z unless there are walls; with walls z runs
/// from −Lz/2 to Lz/2 (the paper's axis, from mid-gap). `timestep` is the event count:
/// an event-driven run has no time step.
pub fn lammps_dump(s: &Snapshot, diameter: f64, timestep: u64) -> String {
    let [lx, ly, lz] = s.lengths;
    let walled = !s.walls.is_empty();
    let (zlo, zhi, zbound) = if walled { (-0.5 * lz, 0.5 * lz, "ff") } else { (0.0, lz, "pp") };
    let radius = 0.5 * diameter;
    let mut out = String::with_capacity(160 * (s.positions.len() + s.walls.len() + 2));
    let _ = write!(
        out,
        "ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ATOMS\n{}\nITEM: BOX BOUNDS pp pp {zbound}\n\
         0 {lx:e}\n0 {ly:e}\n{zlo:e} {zhi:e}\nITEM: ATOMS id type x y z vx vy vz omegax omegay omegaz radius\n",
        s.positions.len() + s.walls.len()
    );
    for (i, (r, v)) in s.positions.iter().zip(&s.velocities).enumerate() {
        let w = s.spins.get(i).copied().unwrap_or_default();
        let _ = writeln!(
            out,
            "{} 1 {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {radius:e}",
            i + 1,
            r.x,
            r.y,
            r.z,
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z
        );
    }
    for (k, (r, v)) in s.walls.iter().enumerate() {
        let id = s.positions.len() + k + 1;
        let _ = writeln!(out, "{id} 2 {:e} {:e} {:e} {:e} {:e} {:e} 0 0 0 {radius:e}", r.x, r.y, r.z, v.x, v.y, v.z);
    }
    out
}

/// Columns of doubles, all of one length, as a Parquet file (one row group, Snappy).
pub fn parquet_table(columns: &[(&str, Vec<f64>)]) -> Result<Vec<u8>, ParquetError> {
    let rows = columns.first().map_or(0, |(_, c)| c.len());
    if columns.iter().any(|(_, c)| c.len() != rows) {
        return Err(ParquetError::General("columns of different lengths".into()));
    }
    let fields = columns
        .iter()
        .map(|(name, _)| {
            Type::primitive_type_builder(name, PhysicalType::DOUBLE)
                .with_repetition(Repetition::REQUIRED)
                .build()
                .map(Arc::new)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let schema = Arc::new(Type::group_type_builder("granflow").with_fields(fields).build()?);
    let properties = Arc::new(WriterProperties::builder().set_compression(Compression::SNAPPY).build());
    let mut out = Vec::new();
    let mut writer = SerializedFileWriter::new(&mut out, schema, properties)?;
    let mut group = writer.next_row_group()?;
    let mut values = columns.iter().map(|(_, c)| c);
    while let Some(mut column) = group.next_column()? {
        let data = values.next().ok_or_else(|| ParquetError::General("schema and columns differ".into()))?;
        column.typed::<DoubleType>().write_batch(data, None, None)?;
        column.close()?;
    }
    group.close()?;
    writer.close()?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::Vec3;

    /// The dump's header is what LAMMPS readers expect, and each line holds its atom.
    #[test]
    fn lammps_dump_lists_grains_then_wall_spheres() {
        let s = Snapshot {
            lengths: [2.0, 3.0, 4.0],
            positions: vec![Vec3::new(0.5, 1.0, -1.0)],
            velocities: vec![Vec3::new(1.0, 0.0, 0.0)],
            spins: vec![Vec3::new(0.0, 0.0, 7.0)],
            walls: vec![(Vec3::new(1.0, 1.0, 2.0), Vec3::new(-0.5, 0.0, 0.0))],
        };
        let text = lammps_dump(&s, 0.2, 42);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(&lines[..5], ["ITEM: TIMESTEP", "42", "ITEM: NUMBER OF ATOMS", "2", "ITEM: BOX BOUNDS pp pp ff"]);
        assert_eq!(lines[7], "-2e0 2e0");
        let grain: Vec<f64> = lines[9].split(' ').map(|x| x.parse().unwrap()).collect();
        assert_eq!(grain, [1.0, 1.0, 0.5, 1.0, -1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 7.0, 0.1]);
        assert!(lines[10].starts_with("2 2 1e0 1e0 2e0 -5e-1"));
    }

    #[test]
    fn parquet_refuses_ragged_columns() {
        assert!(parquet_table(&[("a", vec![1.0, 2.0]), ("b", vec![1.0])]).is_err());
        let bytes = parquet_table(&[("a", vec![1.0, 2.0]), ("b", vec![3.0, 4.0])]).unwrap();
        assert_eq!((&bytes[..4], &bytes[bytes.len() - 4..]), (&b"PAR1"[..], &b"PAR1"[..]));
    }
}
