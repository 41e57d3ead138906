"""Per-cell differences between two runs' tables, from their ``summary.json``.

A run folder holds ``summary.json`` (one dataset) or sub-folders that do
(several datasets); datasets are matched by folder name. A summary written
before search and decision were counted apart has no such cells: those
tables show only the other run's side (an en dash for the missing one).
"""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import UserError
from ._outcomes import OUTCOME_HEADERS, OUTCOMES
from ._tables import TABLE_TITLES, fmt, markdown_table


def load_summaries(run: str | Path) -> dict[str, dict]:
    """``{dataset: summary}`` of a run folder."""
    run = Path(run)
    files = [run / "summary.json"] if (run / "summary.json").exists() else sorted(run.glob("*/summary.json"))
    if not files:
        raise UserError(f"{run}: no summary.json here or in its sub-folders; run `groundmap bench --out {run}`")
    out = {}
    for path in files:
        try:
            summary = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise UserError(f"{path}: not a readable summary ({exc}); rerun the benchmark") from exc
        out[summary.get("dataset") or path.parent.name] = summary
    return out


def delta(a, b) -> str:
    """``"a → b (+d)"`` for two percentages; a missing side is an en dash."""
    if a is None or b is None:
        return f"{fmt(a)} → {fmt(b)}"
    return f"{fmt(a)} → {fmt(b)} ({b - a:+.1f})"


def _cells(summary: dict, key: str) -> dict:
    if key in OUTCOMES:
        return {m: {c: d[key] for c, d in per.items()} for m, per in summary.get("outcomes", {}).items()}
    if key == "offmap":
        return {m: {c: d["false_location_pct"] for c, d in per.items()} for m, per in summary["offmap"].items()}
    if key == "median":
        return {m: {c: d["median_error_mm"] for c, d in det["crops"].items()}
                for m, det in summary["details"].items()}
    return summary["tables"][key]


def compare_summaries(a: dict, b: dict) -> str:
    """Markdown tables of ``a → b (±pp)`` for Tables 5.1–5.4, search right, false and declined, median
    error and false locations."""
    titles = {**{k: TABLE_TITLES[k].split(":")[0] + " (% correct)" for k in ("5.1", "5.2", "5.3", "5.4")},
              **{k: f"{OUTCOME_HEADERS[k].removesuffix(' %').capitalize()} (% of on-map queries)"
                 for k in ("search_right", "false", "declined")},
              "median": "Median error of correct locations (mm)",
              "offmap": "False locations on off-map queries (%)"}
    lines = []
    for key, title in titles.items():
        cells_a, cells_b = _cells(a, key), _cells(b, key)
        methods = list(dict.fromkeys([*cells_a, *cells_b]))
        columns = list(dict.fromkeys([c for m in methods for c in [*cells_a.get(m, {}), *cells_b.get(m, {})]]))
        if not methods or not columns:
            continue
        rows = [[m, *(delta(cells_a.get(m, {}).get(c), cells_b.get(m, {}).get(c)) for c in columns)]
                for m in methods]
        lines += [f"## {title}", "", *markdown_table(["method", *columns], rows)]
    return "\n".join(lines)


def compare_runs(run_a, run_b) -> str:
    """The comparison of every dataset the two runs share, as markdown."""
    sa, sb = load_summaries(run_a), load_summaries(run_b)
    shared = [d for d in sa if d in sb]
    if not shared:
        raise UserError(f"{run_a} and {run_b} share no dataset ({', '.join(sa)} vs {', '.join(sb)})")
    return "\n".join(f"# {run_a} → {run_b}: dataset `{d}`\n\n" + compare_summaries(sa[d], sb[d]) for d in shared)
