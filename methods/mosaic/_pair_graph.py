"""The picture of a pair-graph mosaic's report: frames at their placements, pairs coloured by residual."""

from __future__ import annotations

import numpy as np

from ..._pictures import save_figure
from ...errors import UserError


def save_pair_graph(report: dict, path) -> None:
    """Draw the pair graph of a global mosaic report as a PNG.

    Nodes sit at the frame placements (map pixels, y down); accepted pairs
    are solid lines coloured by their residual, rejected pairs dashed grey
    (failed the threshold, edge or deviation test) or dashed red (outliers
    of the placement solve).

    Parameters
    ----------
    report : dict
        ``MosaicResult.report`` of :func:`._pipeline.mosaic_global` (or a map's
        ``meta["mosaic"]``).
    path : path-like
        Output PNG, written atomically.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    if report.get("strategy") != "global":
        raise UserError("pair graph: the map was not built with mosaic='global'; rebuild it with that config")
    xy = {n["frame"]: (n["x"], n["y"]) for n in report["nodes"]}
    accepted = [r for r in report["pairs"] if r["accepted"]]
    rejected = [r for r in report["pairs"] if not r["accepted"]]
    fig, ax = plt.subplots(figsize=(7, 7))
    residuals = np.array([r["residual_px"] for r in accepted], float)
    if accepted:
        lines = LineCollection([[xy[r["a"]], xy[r["b"]]] for r in accepted], cmap="viridis", linewidths=2,
                               array=residuals)
        lines.set_clim(0.0, max(1.0, float(residuals.max())))
        ax.add_collection(lines)
        fig.colorbar(lines, ax=ax, shrink=0.7, label="pair residual (px)")
    for r in rejected:
        (xa, ya), (xb, yb) = xy[r["a"]], xy[r["b"]]
        ax.plot([xa, xb], [ya, yb], "--", color="tab:red" if r["rejected_by"] == "outlier" else "0.6", lw=1)
    pts = np.array(list(xy.values()))
    ax.plot(pts[:, 0], pts[:, 1], "o", color="k", ms=3)
    c = report["consistency"]
    ax.set_title(f"pair graph: {c['accepted']}/{c['pairs']} pairs accepted, "
                 f"RMS residual {c['rms_residual_px']} px\n"
                 f"dashed grey: rejected ({', '.join(f'{k} {v}' for k, v in c['rejected'].items())}); "
                 "dashed red: outlier", fontsize=9)
    ax.set_aspect("equal")
    ax.invert_yaxis()
    ax.set_xlabel("map x (px)")
    ax.set_ylabel("map y (px)")
    save_figure(fig, path, dpi=110, bbox_inches="tight")
