"""Reads a job's exports with independent readers (pyarrow, pandas, ASE) and prints
what they hold as JSON, for tests/exports.rs to compare with what the run wrote.
usage: python3 read_back.py RESULTS_DIR"""
import json
import sys

import ase.io
import pandas
import pyarrow.parquet

out_dir = sys.argv[1]
seen = {}

stress = pyarrow.parquet.read_table(f"{out_dir}/stress.parquet")
seen["stress_parquet"] = {name: stress.column(name).to_pylist() for name in stress.column_names}
energy = pyarrow.parquet.read_table(f"{out_dir}/energy.parquet")
seen["energy_parquet"] = {name: energy.column(name).to_pylist() for name in energy.column_names}
csv = pandas.read_csv(f"{out_dir}/stress.csv")
seen["stress_csv"] = {name: csv[name].tolist() for name in csv.columns}

dump = ase.io.read(f"{out_dir}/final_state.lammpstrj", format="lammps-dump-text")
seen["dump"] = {
    "count": len(dump),
    "types": dump.get_atomic_numbers().tolist(),
    "positions": dump.get_positions().tolist(),
    "cell": dump.cell.lengths().tolist(),
    "pbc": dump.pbc.tolist(),
}
xyz = ase.io.read(f"{out_dir}/final_state.xyz", format="extxyz")
seen["xyz"] = {
    "count": len(xyz),
    "symbols": sorted(set(xyz.get_chemical_symbols())),
    "positions": xyz.get_positions().tolist(),
    "cell": xyz.cell.lengths().tolist(),
    "pbc": xyz.pbc.tolist(),
    "omega": xyz.arrays["omega"].tolist() if "omega" in xyz.arrays else None,
}
print(json.dumps(seen))
