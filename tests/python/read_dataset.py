#!/usr/bin/env python3
"""Read a dfsim Parquet dataset folder with pyarrow, pandas, Polars and DuckDB.

Checks that the four readers see the same row count, the same columns in the same
order, numeric columns as numeric types (never object), `run_id` as unsigned 64-bit
with the same values, and the requested footer key-value metadata in every part.
Prints one summary line and exits 1 on any failure, 2 on bad arguments.

    python3 tests/python/read_dataset.py DIR/metrics --expect-rows 2500 --kv seed
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import duckdb
import pandas as pd
import polars as pl
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq

PART = re.compile(r"^part-\d{5,}(-\d{5,})?\.parquet$")
ID = "run_id"


class Checks:
    """Collects failures so that one run reports all of them."""

    def __init__(self) -> None:
        self.failures: list[str] = []

    def expect(self, ok: bool, message: str) -> None:
        if not ok:
            self.failures.append(message)


def sql_string(text: str) -> str:
    return "'" + text.replace("'", "''") + "'"


def main() -> int:
    try:
        return run()
    except Exception as error:  # a reader that raises is a failure, reported on one line
        print(f"read_dataset: FAIL {type(error).__name__}: {error}".splitlines()[0])
        return 1


def run() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", type=Path, help="dataset folder of part-NNNNN.parquet files")
    parser.add_argument("--expect-rows", type=int, required=True, help="expected total rows")
    parser.add_argument(
        "--kv", action="append", default=[], metavar="KEY", help="footer key every part must hold"
    )
    args = parser.parse_args()
    folder: Path = args.dataset
    checks = Checks()

    if not folder.is_dir():
        print(f"read_dataset: FAIL {folder} is not a folder")
        return 1
    entries = sorted(p.name for p in folder.iterdir())
    parts = [folder / n for n in entries if PART.match(n) and (folder / n).is_file()]
    stray = [n for n in entries if not PART.match(n)]
    checks.expect(not stray, f"stray entries in the dataset folder: {stray}")
    checks.expect(bool(parts), "no part files")
    glob = str(folder / "*.parquet")

    # pyarrow: the dataset API and read_table on the folder; its schema is the reference.
    table = ds.dataset(str(folder), format="parquet").to_table()
    table2 = pq.read_table(str(folder))
    schema = table.schema
    columns = schema.names
    numeric = [f.name for f in schema if pa.types.is_integer(f.type) or pa.types.is_floating(f.type)]
    rows = {"pyarrow.dataset": table.num_rows, "pq.read_table": table2.num_rows}
    names = {"pyarrow.dataset": columns, "pq.read_table": table2.schema.names}
    ids: dict[str, list[int]] = {}
    has_id = ID in columns
    if has_id:
        checks.expect(schema.field(ID).type == pa.uint64(), f"pyarrow: {ID} is {schema.field(ID).type}")
        ids["pyarrow"] = table.column(ID).to_pylist()

    # pandas on the folder.
    df = pd.read_parquet(str(folder))
    rows["pandas"] = len(df)
    names["pandas"] = list(df.columns)
    for c in numeric:
        dtype = df[c].dtype
        checks.expect(
            dtype != object and pd.api.types.is_numeric_dtype(dtype),
            f"pandas: numeric column {c} came out as {dtype}",
        )
    if has_id:
        nulls = bool(df[ID].isna().any())
        checks.expect(nulls or str(df[ID].dtype) == "uint64", f"pandas: {ID} is {df[ID].dtype}")
        ids["pandas"] = [int(v) for v in df[ID].tolist()]

    # Polars, eager and lazy, on a glob of the parts.
    eager = pl.read_parquet(glob)
    lazy = pl.scan_parquet(glob).collect()
    for label, frame in (("polars.read_parquet", eager), ("polars.scan_parquet", lazy)):
        rows[label] = frame.height
        names[label] = frame.columns
        for c in numeric:
            checks.expect(frame.schema[c].is_numeric(), f"{label}: numeric column {c} is {frame.schema[c]}")
        if has_id:
            checks.expect(frame.schema[ID] == pl.UInt64, f"{label}: {ID} is {frame.schema[ID]}")
    if has_id:
        ids["polars"] = eager[ID].to_list()

    # DuckDB on a glob of the parts.
    con = duckdb.connect()
    source = f"read_parquet({sql_string(glob)})"
    rows["duckdb"] = con.execute(f"SELECT count(*) FROM {source}").fetchone()[0]
    described = con.execute(f"DESCRIBE SELECT * FROM {source}").fetchall()
    names["duckdb"] = [r[0] for r in described]
    duck_types = {r[0]: r[1] for r in described}
    duck_numeric = {"UTINYINT", "USMALLINT", "UINTEGER", "UBIGINT", "TINYINT", "SMALLINT",
                    "INTEGER", "BIGINT", "HUGEINT", "FLOAT", "DOUBLE"}
    for c in numeric:
        checks.expect(duck_types.get(c) in duck_numeric, f"duckdb: numeric column {c} is {duck_types.get(c)}")
    if has_id:
        checks.expect(duck_types.get(ID) == "UBIGINT", f"duckdb: {ID} is {duck_types.get(ID)}")
        ids["duckdb"] = [r[0] for r in con.execute(f"SELECT {ID} FROM {source}").fetchall()]

    for label, n in rows.items():
        checks.expect(n == args.expect_rows, f"{label}: {n} rows, expected {args.expect_rows}")
    for label, cols in names.items():
        checks.expect(cols == columns, f"{label}: columns {cols} differ from pyarrow's {columns}")
    if has_id:
        reference = sorted(ids["pyarrow"])
        for label, values in ids.items():
            checks.expect(sorted(values) == reference, f"{label}: {ID} values differ from pyarrow's")

    # Footer key-value metadata, per part, as each reader exposes it.
    kv_duck: dict[str, set[str]] = {}
    for file_name, key in con.execute(
        f"SELECT file_name, key FROM parquet_kv_metadata({sql_string(glob)})"
    ).fetchall():
        kv_duck.setdefault(Path(file_name).name, set()).add(
            key.decode() if isinstance(key, (bytes, bytearray)) else str(key)
        )
    for part in parts:
        arrow_kv = {k.decode() for k in (pq.read_metadata(part).metadata or {})}
        polars_kv = set(pl.read_parquet_metadata(part))
        for key in args.kv:
            checks.expect(key in arrow_kv, f"pyarrow: key {key} missing in {part.name}")
            checks.expect(key in polars_kv, f"polars: key {key} missing in {part.name}")
            checks.expect(key in kv_duck.get(part.name, set()), f"duckdb: key {key} missing in {part.name}")

    readers = "pyarrow,pandas,polars,duckdb"
    if checks.failures:
        for f in checks.failures:
            print(f"  {f}", file=sys.stderr)
        print(f"read_dataset: FAIL {folder}: {len(checks.failures)} problem(s); first: {checks.failures[0]}")
        return 1
    id_note = f"{ID}=uint64" if has_id else f"{ID}=absent"
    print(
        f"read_dataset: OK {folder} parts={len(parts)} rows={args.expect_rows} "
        f"columns={len(columns)} {id_note} kv={','.join(args.kv) or '-'} readers={readers}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
