"""Pictures of a benchmark run (matplotlib, Agg): maps with estimates, error CDFs, Table 5.1 bars.

Written into ``<folder>/figures/``:

- ``map_<method>.png``: the gray mosaic with each on-map query's true
  position (the largest crop) and its best place, joined by a line: green
  located right, red located wrong, blue declined although the best place
  was right; grey crosses where it declined a wrong best place.
- ``error_cdf.png``: per crop, the share of on-map queries located within a
  given map-relative error, one line per method.
- ``table_5_1.png``: Table 5.1 as bars, with the thesis's numbers as markers
  (a down-pointing triangle at 50 for its "lower than 50%").
- ``precision_recall.png``: at the first crop, every answer swept in the
  order of the method's own probability and score, the located decision
  marked (:func:`bench._suite_plots.precision_recall`).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .._pictures import save_figure  # noqa: E402
from . import _thesis as thesis  # noqa: E402
from ._crops import FULL  # noqa: E402
from ._matrix import QUERIES  # noqa: E402

MAX_MAP_PX = 800


def _full_on_map(trials: pd.DataFrame) -> pd.DataFrame:
    return trials[(trials["set"] == QUERIES) & (trials["part"] == FULL)]


def plot_map(gray: np.ndarray, rows: pd.DataFrame, title: str, path: Path) -> None:
    """The gray mosaic with true (dot) and best (line end) positions of ``rows``."""
    step = max(1, int(np.ceil(max(gray.shape) / MAX_MAP_PX)))
    shown = gray[::step, ::step]
    fig, ax = plt.subplots(figsize=(shown.shape[1] / 100, shown.shape[0] / 100 + 0.3))
    fig.subplots_adjust(left=0, right=1, bottom=0, top=1 - 0.3 / (shown.shape[0] / 100 + 0.3))
    ax.imshow(shown, cmap="gray", extent=(-0.5, gray.shape[1] - 0.5, gray.shape[0] - 0.5, -0.5))
    right = rows["search_right"].astype(bool)
    located = rows["located"].astype(bool)
    for sel, colour, label in ((located & right, "limegreen", "located right"), (located & ~right, "red", "false"),
                               (~located & right, "tab:blue", "declined, best place right")):
        sel = rows[sel]
        if len(sel):
            ax.plot(np.stack([sel["true_x_px"], sel["est_x_px"]]), np.stack([sel["true_y_px"], sel["est_y_px"]]),
                    color=colour, linewidth=0.8)
            ax.scatter(sel["true_x_px"], sel["true_y_px"], s=8, color=colour, label=f"{label} ({len(sel)})")
    missed = rows[~located & ~right]
    if len(missed):
        ax.scatter(missed["true_x_px"], missed["true_y_px"], s=14, marker="x", color="0.6",
                   label=f"declined, best place wrong ({len(missed)})")
    ax.set_xlim(-0.5, gray.shape[1] - 0.5)
    ax.set_ylim(gray.shape[0] - 0.5, -0.5)
    ax.set_title(title, fontsize=9)
    ax.legend(loc="lower right", fontsize=7)
    ax.set_axis_off()
    save_figure(fig, path)


def plot_error_cdf(trials: pd.DataFrame, tolerance_mm: float, path: Path) -> None:
    """Share of on-map queries within each map-relative error, per crop and method."""
    full = _full_on_map(trials)
    crops = list(pd.unique(full["crop"]))
    fig, axes = plt.subplots(1, len(crops), figsize=(4.2 * len(crops), 3.4), squeeze=False, sharey=True)
    limit = 5 * tolerance_mm
    grid = np.linspace(0, limit, 400)
    for ax, crop in zip(axes[0], crops):
        for method in pd.unique(full["method"]):
            cell = full[(full["method"] == method) & (full["crop"] == crop)]
            errors = np.sort(cell.loc[cell["located"], "error_mm"].dropna().to_numpy())
            ax.plot(grid, np.searchsorted(errors, grid, side="right") / max(len(cell), 1), label=method)
        ax.axvline(tolerance_mm, color="0.5", linestyle=":", linewidth=1)
        ax.set_title(crop)
        ax.set_xlabel("map-relative error (mm)")
        ax.set_xlim(0, limit)
        ax.set_ylim(0, 1.01)
    axes[0][0].set_ylabel("share of queries")
    axes[0][-1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    save_figure(fig, path)


def plot_table_5_1(summary: dict, path: Path) -> None:
    """Table 5.1 as grouped bars; the thesis's numeric cells as black markers."""
    methods, crops = summary["methods"], summary["crops"]
    cells = summary["tables"]["5.1"]
    width = 0.8 / max(len(crops), 1)
    fig, ax = plt.subplots(figsize=(1.2 * len(methods) + 2, 3.6))
    for i, crop in enumerate(crops):
        x = np.arange(len(methods)) + (i - (len(crops) - 1) / 2) * width
        ax.bar(x, [cells[m][crop] or 0.0 for m in methods], width, label=crop)
        theirs = [(xi, thesis.thesis_value("5.1", m, crop)) for xi, m in zip(x, methods)]
        for below, marker, label in ((False, "_", "thesis"), (True, "v", "thesis <50")):
            marks = [(xi, 50.0 if below else float(v)) for xi, v in theirs if v and v.startswith("<") == below]
            if marks:
                ax.scatter(*zip(*marks), marker=marker, s=60 if below else 120, color="black", zorder=3,
                           label=label if i == 0 else None)
    ax.set_xticks(np.arange(len(methods)), methods, rotation=20)
    ax.set_ylabel("% correct")
    ax.set_ylim(0, 122)
    ax.set_yticks(range(0, 101, 20))
    ax.set_title(f"Table 5.1: all {summary['counts']['queries']} queries")
    ax.legend(fontsize=7, ncols=len(crops) + 2, loc="upper center")
    fig.tight_layout()
    save_figure(fig, path)


def write_figures(folder: Path, trials: pd.DataFrame, summary: dict, maps: dict[str, Path]) -> list[Path]:
    """Write every figure of one dataset into ``folder/figures``; return their paths.

    ``maps`` gives each method's map file; a missing one skips that picture.
    """
    from ..methods._map import GroundMap

    figures = Path(folder) / "figures"
    written = []
    full = _full_on_map(trials)
    first_crop = summary["crops"][0] if summary["crops"] else None
    for method, map_path in maps.items():
        if first_crop is None or not Path(map_path).exists():
            continue
        rows = full[(full["method"] == method) & (full["crop"] == first_crop)]
        path = figures / f"map_{method}.png"
        plot_map(GroundMap.load(map_path).gray, rows, f"{method}: {first_crop} queries", path)
        written.append(path)
    if first_crop is not None:
        written.append(figures / "error_cdf.png")
        plot_error_cdf(trials, summary["tolerance_mm"], written[-1])
        written.append(figures / "table_5_1.png")
        plot_table_5_1(summary, written[-1])
        from ._suite_plots import plot_precision_recall

        written.append(figures / "precision_recall.png")
        plot_precision_recall(trials, first_crop, written[-1], title=f"{summary['dataset']}: all sets")
    return written
