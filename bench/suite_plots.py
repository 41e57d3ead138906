"""The suite's pictures: precision–recall per method, accuracy against time with Pareto fronts, each floor.

- ``precision_recall.png``: per method, over all floors and both on-map
  sets plus the off-map queries, at the leaderboard crop. The method's
  located answers are ranked by its own ``confidence`` and the threshold
  swept: recall = correct answers above it / on-map queries, precision =
  correct / all answers above it (off-map answers count as wrong). A
  method's unlocated answers have no position, so the curve ends at the
  method's own decision, its operating point (marked).
- ``accuracy_vs_ms.png``: one point per (method, crop): % correct of all
  on-map queries of all floors against the median ms per locate; each
  method's Pareto front (no other of its crops both faster and more
  accurate) drawn through its points, as ann-benchmarks draws recall
  against queries per second.
- ``<floor>/floor.png``: the floor truth, a survey frame, and one frame of
  each query set.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .matrix import OFFMAP_SET  # noqa: E402
from .plots import _save  # noqa: E402


def precision_recall(rows: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
    """The swept curve ``(recall, precision)`` and the operating point of ``rows`` (one method, one crop)."""
    on_map = int((rows["set"] != OFFMAP_SET).sum())
    located = rows[rows["located"]].sort_values("confidence", ascending=False, kind="stable")
    hits = np.cumsum(located["correct"].to_numpy(bool))
    claimed = np.arange(1, len(located) + 1)
    # a threshold keeps every answer of at least its confidence: take the last of each tied run
    last = np.r_[located["confidence"].to_numpy()[1:] != located["confidence"].to_numpy()[:-1], True]
    recall = hits[last] / max(on_map, 1)
    precision = hits[last] / claimed[last]
    point = (hits[-1] / max(on_map, 1), hits[-1] / len(located)) if len(located) else (0.0, 0.0)
    return recall, precision, point


def plot_precision_recall(trials: pd.DataFrame, crop: str, path: Path) -> None:
    """Precision against recall per method, swept over its confidence; its ``located`` decision marked."""
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    cell = trials[trials["crop"] == crop]
    for i, method in enumerate(pd.unique(cell["method"])):
        recall, precision, point = precision_recall(cell[cell["method"] == method])
        colour = f"C{i % 10}"
        ax.plot(np.r_[0.0, recall] * 100, np.r_[precision[:1] if len(precision) else [1.0], precision] * 100,
                color=colour, linewidth=1.2, label=method)
        ax.scatter([point[0] * 100], [point[1] * 100], color=colour, edgecolor="black", zorder=3, s=30)
    ax.set_xlabel("recall: correct / on-map queries (%)")
    ax.set_ylabel("precision: correct / located (%)")
    ax.set_xlim(0, 101)
    ax.set_ylim(0, 101)
    ax.set_title(f"All floors, normal + hard + off-map, crop {crop}; dots: the method's own decision", fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    _save(fig, path)


def pareto_front(points: np.ndarray) -> np.ndarray:
    """Indices of the points ``(ms, accuracy)`` that no other point beats on both, by increasing ms."""
    order = np.lexsort((-points[:, 1], points[:, 0]))
    front, best = [], -np.inf
    for i in order:
        if points[i, 1] > best:
            front.append(i)
            best = points[i, 1]
    return np.array(front, int)


def plot_accuracy_vs_ms(trials: pd.DataFrame, path: Path) -> None:
    """% correct against median ms per locate, a point per (method, crop), each method's front joined."""
    on = trials[trials["set"] != OFFMAP_SET]
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for i, method in enumerate(pd.unique(on["method"])):
        mine = on[on["method"] == method]
        stats = mine.groupby("crop", sort=False).agg(ms=("locate_ms", "median"), acc=("correct", "mean"))
        points = np.column_stack([stats["ms"].to_numpy(), 100.0 * stats["acc"].to_numpy()])
        colour = f"C{i % 10}"
        ax.scatter(points[:, 0], points[:, 1], color=colour, s=22)
        front = points[pareto_front(points)]
        ax.plot(front[:, 0], front[:, 1], color=colour, linewidth=1.2, label=method)
        for (ms, acc), crop in zip(points, stats.index):
            ax.annotate(crop, (ms, acc), fontsize=5, xytext=(3, 2), textcoords="offset points", color=colour)
    ax.set_xscale("log")
    ax.set_xlabel("median ms per locate (log)")
    ax.set_ylabel("% correct, all floors, normal + hard")
    ax.set_ylim(0, 101)
    ax.set_title("Accuracy against time: a point per crop, lines join each method's Pareto front", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    _save(fig, path)


def plot_floor(floor: str, truth_picture: np.ndarray | None, frames: dict[str, np.ndarray], path: Path) -> None:
    """The floor (its ``floor.png`` from the recording) above a survey frame and a frame of each set."""
    fig = plt.figure(figsize=(2.4 * max(len(frames), 1), 2.2 + (5.0 if truth_picture is not None else 0)))
    rows = 2 if truth_picture is not None else 1
    grid = fig.add_gridspec(rows, max(len(frames), 1), height_ratios=[3.0, 1.6][-rows:] if rows == 2 else [1])
    if truth_picture is not None:
        top = fig.add_subplot(grid[0, :])
        top.imshow(truth_picture[..., ::-1])
        top.set_title(f"{floor}: the floor, the survey and the queries", fontsize=8)
        top.set_axis_off()
    for k, (name, image) in enumerate(frames.items()):
        ax = fig.add_subplot(grid[rows - 1, k])
        ax.imshow(image[..., ::-1])
        ax.set_title(name, fontsize=7)
        ax.set_axis_off()
    fig.tight_layout()
    _save(fig, path)
