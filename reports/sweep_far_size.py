"""Which ``max_far_size`` for a real building? Replay the shipped real logs with pafartna at a
range of FAR size bounds (the vigilance) and the grid once, and write, into reports/real/,
``far_size_sweep.csv``, ``far_size_sweep.md`` and ``far_size_sweep.png``: how well each map
predicts the next scan (``free_intrusion_mean``, ``hit_coverage_mean``) against its size.

    python reports/sweep_far_size.py          (bash reports/make_report.sh real runs it)
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import matplotlib
import pandas as pd

from pafart_tools.logio.carmen import import_carmen
from pafart_tools.logio.rosbag import import_rosbag
from pafart_tools.replay import replay
from pafart_tools.types import Pose2D

ROOT = Path(__file__).resolve().parent.parent
REAL = ROOT / "datasets" / "real"
SIZES = (0.1, 0.2, 0.3, 0.4, 0.6, 0.8, 1.0)
COLUMNS = ["log", "model", "max_far_size", "n_categories", "model_bytes",
           "free_intrusion_mean", "hit_coverage_mean", "beam_contradiction_mean", "us_per_scan"]


def _logs(work: Path) -> dict[str, Path]:
    intel, people = work / "intel-lab.mcap", work / "people-bag.mcap"
    import_carmen(REAL / "intel-lab-gfs-corrected" / "intel-corrected.log.gz", intel)
    import_rosbag(REAL / "leg-tracker-stationary-people-bag"
                  / "demo_stationary_simple_environment.bag", people,
                  static_pose=Pose2D(0.0, 0.0, 0.0))
    return {"intel-lab": intel, "people-bag": people}


def sweep(work: Path) -> pd.DataFrame:
    rows = []
    for name, log in _logs(work).items():
        runs = [("pafartna", size) for size in SIZES] + [("grid", None)]
        for model, size in runs:
            settings = {} if size is None else {"max_far_size": size}
            s = replay(log, work / f"{name}-{model}-{size}", model=model,
                       settings=settings).summary
            rows.append({"log": name, "model": model, "max_far_size": size,
                         **{k: s[k] for k in COLUMNS[3:]}})
    return pd.DataFrame(rows, columns=COLUMNS)


def _markdown(table: pd.DataFrame) -> str:
    shown = table.assign(
        max_far_size=table["max_far_size"].map(lambda v: "–" if pd.isna(v) else f"{v:g}"),
        n_categories=table["n_categories"].map(lambda v: f"{v:,.0f}"),
        model_bytes=(table["model_bytes"] / 1000).map(lambda v: f"{v:,.1f}"),
        us_per_scan=table["us_per_scan"].map(lambda v: f"{v:,.0f}"),
    ).rename(columns={"n_categories": "FARs or cells", "model_bytes": "model kB",
                      "us_per_scan": "µs per scan"})
    for k in ("free_intrusion_mean", "hit_coverage_mean", "beam_contradiction_mean"):
        shown[k] = shown[k].map(lambda v: f"{v:.3f}")
    header = "| " + " | ".join(shown.columns) + " |"
    rule = "| " + " | ".join("---" if c in ("log", "model") else "---:" for c in shown.columns)
    body = ["| " + " | ".join(str(v) for v in row) + " |" for row in shown.itertuples(index=False)]
    return "\n".join([header, rule + " |", *body]) + "\n"


def _plot(table: pd.DataFrame, path: Path) -> None:
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for n, (name, group) in enumerate(table.groupby("log", sort=False)):
        fars, grid = group[group.model == "pafartna"], group[group.model == "grid"].iloc[0]
        colour = f"C{n}"
        for ax, key in zip(axes, ("free_intrusion_mean", "hit_coverage_mean", "model_bytes"),
                           strict=True):
            ax.plot(fars.max_far_size, fars[key], "o-", color=colour, label=f"{name} pafartna")
            ax.axhline(grid[key], color=colour, ls="--", lw=1, label=f"{name} grid 0.05 m")
    labels = ("free intrusion, mean (lower is better)", "hit coverage, mean (higher is better)",
              "model size (bytes)")
    for ax, label in zip(axes, labels, strict=True):
        ax.set_xlabel("max_far_size (m)")
        ax.set_title(label, fontsize=9)
        ax.grid(alpha=0.3)
    axes[2].set_yscale("log")
    axes[0].legend(fontsize=7)
    fig.suptitle("Real logs: pafartna's vigilance trade-off against a 0.05 m grid", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(out: Path = ROOT / "reports" / "real") -> None:
    with tempfile.TemporaryDirectory() as work:
        table = sweep(Path(work))
    out.mkdir(parents=True, exist_ok=True)
    table.to_csv(out / "far_size_sweep.csv", index=False)
    (out / "far_size_sweep.md").write_text(_markdown(table))
    _plot(table, out / "far_size_sweep.png")
    print(_markdown(table), file=sys.stdout)


if __name__ == "__main__":
    main()
