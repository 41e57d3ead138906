"""The suite's pictures: precision–recall per method, accuracy against time with Pareto fronts, each floor.

- ``precision_recall.png``: per method, over all floors and both on-map
  sets plus the off-map queries (copies left out), at the leaderboard crop.
  Every answer, located or not, carries its best place; the answers are
  ranked by the method's own probability and score (:func:`answer_order`:
  ``chance`` first, smaller surer, then ``score``) and the threshold swept
  over all of them: recall = answers above it whose best place is right /
  on-map queries, precision = those / all answers above it (off-map answers
  count as wrong). The method's own ``located`` decision is marked.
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

from .._pictures import save_figure  # noqa: E402
from ._matrix import OFFMAP_SET  # noqa: E402


def answer_order(rows: pd.DataFrame) -> np.ndarray:
    """Positions of ``rows`` from surest to least sure: by ``chance`` (smaller is surer), ties by
    ``score`` (higher is surer). A method without a probability gives chance 0 to located answers and
    1 to the others, so its located answers come first, each group by its score."""
    return np.lexsort((-rows["score"].to_numpy(float), rows["chance"].to_numpy(float)))


def precision_recall(rows: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
    """The swept curve ``(recall, precision)`` over all answers of ``rows`` (one method, one crop), and
    the operating point of its own ``located`` decision."""
    rows = rows[~rows["copy"].astype(bool)]
    on_map = (rows["set"] != OFFMAP_SET).to_numpy()
    right = rows["search_right"].to_numpy(bool) & on_map
    order = answer_order(rows)
    hits = np.cumsum(right[order])
    claimed = np.arange(1, len(rows) + 1)
    # a threshold keeps every answer at least as sure: take the last of each tied run
    keys = np.column_stack([rows["chance"].to_numpy(float)[order], rows["score"].to_numpy(float)[order]])
    last = np.r_[(keys[1:] != keys[:-1]).any(axis=1), True] if len(rows) else np.zeros(0, bool)
    n_on = max(int(on_map.sum()), 1)
    located = rows["located"].to_numpy(bool)
    kept = int(located.sum())
    point = (float((located & right).sum()) / n_on, float((located & right).sum()) / kept) if kept else (0.0, 0.0)
    return hits[last] / n_on, hits[last] / claimed[last], point


def plot_precision_recall(trials: pd.DataFrame, crop: str, path: Path,
                          title: str = "All floors, normal + hard + off-map") -> None:
    """Precision against recall per method, swept over all its answers in :func:`answer_order`; its
    ``located`` decision marked."""
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    cell = trials[trials["crop"] == crop]
    for i, method in enumerate(pd.unique(cell["method"])):
        recall, precision, point = precision_recall(cell[cell["method"] == method])
        colour = f"C{i % 10}"
        ax.plot(np.r_[0.0, recall] * 100, np.r_[precision[:1] if len(precision) else [1.0], precision] * 100,
                color=colour, linewidth=1.2, label=method)
        ax.scatter([point[0] * 100], [point[1] * 100], color=colour, edgecolor="black", zorder=3, s=30)
    ax.set_xlabel("recall: right answers kept / on-map queries (%)")
    ax.set_ylabel("precision: right / answers kept (%)")
    ax.set_xlim(0, 101)
    ax.set_ylim(0, 101)
    ax.set_title(f"{title} (copies left out), crop {crop}\nevery answer swept by chance, then score; "
                 "dots: the method's own decision", fontsize=8)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    save_figure(fig, path)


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
    save_figure(fig, path)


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
    save_figure(fig, path)
