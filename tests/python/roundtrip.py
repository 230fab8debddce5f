#!/usr/bin/env python3
"""Rewrite a dfsim results folder with pandas, pyarrow, Polars and DuckDB, and read it back.

For every writer and every codec it supports (its default first), the folder DIR is
copied to OUT/WRITER-CODEC with each part of DIR/metrics (and of DIR/trajectories for the
default codec) rewritten by that tool, part by part under the same name. Then:

- `dfsim compare COPY DIR` must say the data equal the original (exit 0);
- `dfsim status COPY` must read it (exit 0);
- for the default codec, `dfsim report COPY` and, when DIR has trajectories,
  `dfsim plot COPY --run ID` must read it too (exit 0);
- the Parquet codec each copy holds must be the one asked for, so that no tool silently
  wrote another.

Prints one line per copy, a summary, and exits 1 on any failure, 2 on bad arguments.

    python3 tests/python/roundtrip.py DIR OUT --dfsim target/release/dfsim
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Callable

import duckdb
import pandas as pd
import polars as pl
import pyarrow.parquet as pq

# codec name per writer as the writer spells it -> the codec pyarrow reads in the footer
# (each writer's lz4 is Parquet's LZ4_RAW, which pyarrow's metadata calls LZ4).
CODECS: dict[str, list[tuple[str | None, str]]] = {
    "pyarrow": [(None, "SNAPPY"), ("gzip", "GZIP"), ("lz4", "LZ4"), ("zstd", "ZSTD")],
    "pandas": [(None, "SNAPPY"), ("gzip", "GZIP"), ("lz4", "LZ4"), ("zstd", "ZSTD")],
    "polars": [(None, "ZSTD"), ("snappy", "SNAPPY"), ("gzip", "GZIP"), ("lz4", "LZ4")],
    "duckdb": [(None, "SNAPPY"), ("gzip", "GZIP"), ("lz4", "LZ4"), ("zstd", "ZSTD")],
}


def write_pyarrow(src: Path, dst: Path, codec: str | None) -> None:
    # Carry the file's key-value metadata over, dfsim's checksum keys included, as a
    # user keeping provenance would: a foreign writer's copy of them, which no longer
    # describes the bytes, must not make the part read as corrupt.
    table = pq.read_table(src)
    table = table.replace_schema_metadata(pq.read_metadata(src).metadata)
    pq.write_table(table, dst, **({"compression": codec} if codec else {}))


def write_pandas(src: Path, dst: Path, codec: str | None) -> None:
    frame = pd.read_parquet(src)
    frame.to_parquet(dst, index=False, **({"compression": codec} if codec else {}))


def write_polars(src: Path, dst: Path, codec: str | None) -> None:
    frame = pl.read_parquet(src)
    frame.write_parquet(dst, **({"compression": codec} if codec else {}))


def write_duckdb(src: Path, dst: Path, codec: str | None) -> None:
    option = f", COMPRESSION {codec}" if codec else ""
    quote = lambda p: "'" + str(p).replace("'", "''") + "'"  # noqa: E731
    duckdb.sql(
        f"COPY (SELECT * FROM read_parquet({quote(src)})) TO {quote(dst)} (FORMAT PARQUET{option})"
    )


WRITERS: dict[str, Callable[[Path, Path, str | None], None]] = {
    "pyarrow": write_pyarrow,
    "pandas": write_pandas,
    "polars": write_polars,
    "duckdb": write_duckdb,
}


def codecs_of(path: Path) -> set[str]:
    meta = pq.read_metadata(path)
    return {
        meta.row_group(g).column(c).compression
        for g in range(meta.num_row_groups)
        for c in range(meta.num_columns)
    }


def dfsim(binary: str, *args: str) -> tuple[int, str]:
    """Runs dfsim; its exit code and the last line it printed (stderr first)."""
    done = subprocess.run([binary, *args], capture_output=True, text=True)
    lines = (done.stderr.strip() or done.stdout.strip()).splitlines()
    return done.returncode, lines[-1] if lines else ""


def first_run_id(folder: Path) -> int:
    return int(pq.read_table(folder / "metrics", columns=["run_id"]).column(0)[0].as_py())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path, help="a folder `dfsim run` wrote")
    parser.add_argument("out", type=Path, help="a new folder for the rewritten copies")
    parser.add_argument("--dfsim", default="dfsim", help="the dfsim binary")
    args = parser.parse_args()
    source: Path = args.dir
    if not (source / "metrics").is_dir():
        print(f"roundtrip: {source} holds no metrics folder", file=sys.stderr)
        return 2
    trajectories = (source / "trajectories").is_dir()
    run_id = first_run_id(source)
    failures: list[str] = []
    copies = 0
    for writer, codecs in CODECS.items():
        for codec, expected in codecs:
            name = f"{writer}-{codec or 'default'}"
            copy = args.out / name
            shutil.copytree(source, copy, ignore=shutil.ignore_patterns("report.html", "merged"))
            datasets = ["metrics"] + (["trajectories"] if trajectories and codec is None else [])
            found: set[str] = set()
            for dataset in datasets:
                for part in sorted((source / dataset).glob("part-*.parquet")):
                    target = copy / dataset / part.name
                    target.unlink()
                    WRITERS[writer](part, target, codec)
                    found |= codecs_of(target)
            problems = []
            if found != {expected}:
                problems.append(f"holds codecs {sorted(found)}, expected {expected}")
            checks = [("compare", str(copy), str(source)), ("status", str(copy))]
            if codec is None:
                checks.append(("report", str(copy), "--quiet"))
                if trajectories:
                    plot = str(copy / "run.svg")
                    checks.append(("plot", str(copy), "--run", str(run_id), "--out", plot, "--quiet"))
            for check in checks:
                code, last = dfsim(args.dfsim, *check)
                if code != 0:
                    problems.append(f"`dfsim {check[0]}` exited {code}: {last}")
            copies += 1
            verdict = "ok" if not problems else "FAIL " + "; ".join(problems)
            print(f"roundtrip: {name:<16} {'+'.join(datasets):<21} {verdict}")
            failures.extend(f"{name}: {p}" for p in problems)
    print(f"roundtrip: {copies} copies, {len(failures)} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
