"""Draw a heat map of one similarity metric from a dfsim campaign's metrics dataset.

The same table is read twice, with Polars and with pandas, to show that both read the
dataset folder as it is; the pandas frame is pivoted and drawn with matplotlib.

    python3 examples/heatmap.py DIR [--x lambda_t] [--y lambda_m] [--metric nrmse_x] [--out heatmap.png]

DIR is the folder `dfsim run CAMPAIGN --out DIR` wrote; DIR/metrics holds the parts.
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed

import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402
import polars as pl  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dir", type=Path)
    p.add_argument("--x", default="lambda_t", help="column along the horizontal axis")
    p.add_argument("--y", default="lambda_m", help="column along the vertical axis")
    p.add_argument("--metric", default="nrmse_x")
    p.add_argument("--out", type=Path, default=Path("heatmap.png"))
    a = p.parse_args()
    metrics = a.dir / "metrics"

    # Polars: lazy scan of every part, only ok runs, worst value per cell.
    cells = (
        pl.scan_parquet(metrics / "*.parquet")
        .filter(pl.col("status") == "ok")
        .group_by(a.x, a.y)
        .agg(pl.col(a.metric).max())
        .sort(a.x, a.y)
        .collect()
    )
    print(f"Polars: {cells.height} cells of {a.metric} over {a.x} x {a.y}")

    # pandas: the whole folder through pyarrow; status is a category here.
    df = pd.read_parquet(metrics)
    df = df[df["status"] == "ok"]
    grid = df.pivot_table(index=a.y, columns=a.x, values=a.metric, aggfunc="max")
    for x, y, v in cells.iter_rows():
        assert grid.loc[y, x] == v, f"pandas and Polars disagree at {a.x}={x}, {a.y}={y}"

    fig, ax = plt.subplots(figsize=(1.6 * grid.shape[1] + 3, 1.0 * grid.shape[0] + 2.5))
    im = ax.imshow(grid.to_numpy(), origin="lower", cmap="viridis", aspect="auto")
    ax.set_xticks(range(grid.shape[1]), [f"{v:g}" for v in grid.columns])
    ax.set_yticks(range(grid.shape[0]), [f"{v:g}" for v in grid.index])
    lo, hi = im.get_clim()
    for (i, j), v in pd.DataFrame(grid.to_numpy()).stack().items():
        dark = hi == lo or (v - lo) / (hi - lo) < 0.6  # white text on the dark end
        ax.text(j, i, f"{v:.2e}", ha="center", va="center", color="w" if dark else "k")
    ax.set_xlabel(a.x)
    ax.set_ylabel(a.y)
    ax.set_title(f"{a.metric} (max over the other axes, ok runs)")
    fig.colorbar(im, ax=ax, label=a.metric)
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
