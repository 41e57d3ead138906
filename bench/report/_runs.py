"""Read run folders as the report sees them: benchmark runs (one dataset, several, or the suite) and
tracking tables.

A folder is recognised by the files the commands write: ``summary.json``
with ``tables`` (``groundmap bench``, one dataset), ``summary.json`` with
``leaderboard`` (``groundmap bench --suite``), ``tracking.json``
(``groundmap tracking-table``), or sub-folders holding the first kind (a
bench matrix of several datasets). Nothing is recomputed here.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from ...errors import UserError

#: Shown wherever a run did not record what a page asks for.
NOT_RECORDED = "not recorded"


@dataclass
class Floor:
    """One dataset (a floor) of a benchmark run: its trials, and its own summary for a plain bench run."""

    run: str
    name: str
    folder: Path
    methods: list[str]
    crops: list[str]
    summary: dict | None = None
    _trials: pd.DataFrame | None = field(default=None, repr=False)
    _cells: dict | None = field(default=None, repr=False)

    @property
    def key(self) -> str:
        """The floor's name on the site (run and floor)."""
        return f"{self.run}-{self.name}"

    @property
    def trials(self) -> pd.DataFrame:
        """``trials.csv``, read on first use."""
        if self._trials is None:
            path = self.folder / "trials.csv"
            if not path.exists():
                raise UserError(f"{path}: missing; the run folder {self.folder} needs its trials.csv")
            self._trials = pd.read_csv(path, keep_default_na=True)
        return self._trials

    @property
    def maps(self) -> pd.DataFrame | None:
        """``maps.csv`` (each method's map: build time by stage, size in memory), None for a run
        written before it was recorded."""
        path = self.folder / "maps.csv"
        return pd.read_csv(path) if path.exists() else None

    def cell(self, method: str, crop: str) -> pd.DataFrame:
        """The trials of one method at one crop (grouped once: a page asks for each cell many times)."""
        if self._cells is None:
            self._cells = {key: rows for key, rows in self.trials.groupby(["method", "crop"], sort=False)}
        return self._cells.get((method, crop), self.trials.iloc[:0])


@dataclass
class BenchRun:
    """A ``groundmap bench`` run: ``kind`` is ``"bench"`` or ``"suite"``; ``summary`` the suite's."""

    name: str
    folder: Path
    kind: str
    floors: list[Floor]
    provenance: dict | None
    summary: dict | None = None


@dataclass
class TrackingRun:
    """A ``groundmap tracking-table`` folder: its ``tracking.json``."""

    name: str
    folder: Path
    data: dict

    @property
    def provenance(self) -> dict | None:
        return self.data.get("provenance")


def _json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise UserError(f"{path}: cannot be read as JSON ({exc}); write it again with groundmap bench") from None
    if not isinstance(data, dict):
        raise UserError(f"{path}: not a summary (a JSON object); write it again with groundmap bench")
    return data


def _bench_floor(run: str, folder: Path, summary: dict) -> Floor:
    return Floor(run, summary.get("dataset") or folder.name, folder, list(summary["methods"]),
                 list(summary["crops"]), summary)


def _suite(name: str, folder: Path, summary: dict) -> BenchRun:
    crops = sorted({c for f in summary["floors"] for c in _crops_of(folder / f)}, key=_crop_order)
    floors = [Floor(name, f, folder / f, list(summary["methods"]), crops) for f in summary["floors"]]
    return BenchRun(name, folder, "suite", floors, summary.get("provenance"), summary)


def _crops_of(folder: Path) -> list[str]:
    path = folder / "trials.csv"
    if not path.exists():
        raise UserError(f"{path}: missing; the suite folder {folder.parent} needs a trials.csv per floor")
    return list(pd.unique(pd.read_csv(path, usecols=["crop"])["crop"]))


def _crop_order(crop: str) -> int:
    h, _, w = crop.partition("x")
    return -int(h) * int(w)


def load_run(folder: Path, name: str | None = None) -> BenchRun | TrackingRun:
    """The run in ``folder`` (see the module docstring).

    Raises
    ------
    UserError
        ``folder`` is missing or holds none of the files a run writes.
    """
    folder = Path(folder)
    name = name or folder.resolve().name
    if not folder.is_dir():
        raise UserError(f"{folder}: no such run folder")
    if (folder / "tracking.json").exists():
        data = _json(folder / "tracking.json")
        if not isinstance(data.get("rows"), list):
            raise UserError(f"{folder / 'tracking.json'}: has no rows; write it with groundmap tracking-table")
        return TrackingRun(name, folder, data)
    if (folder / "summary.json").exists():
        summary = _json(folder / "summary.json")
        if "leaderboard" in summary:
            return _suite(name, folder, summary)
        if "tables" in summary:
            return BenchRun(name, folder, "bench", [_bench_floor(name, folder, summary)],
                            summary.get("provenance"))
    subs = [sub for sub in sorted(folder.iterdir()) if (sub / "summary.json").exists()]
    summaries = [(sub, _json(sub / "summary.json")) for sub in subs]
    floors = [_bench_floor(name, sub, s) for sub, s in summaries if "tables" in s]
    if not floors:
        raise UserError(f"{folder}: not a run folder (no summary.json or tracking.json in it or its sub-folders); "
                        "give a folder written by groundmap bench or groundmap tracking-table")
    return BenchRun(name, folder, "bench", floors, floors[0].summary.get("provenance"))


def load_runs(folders: list[Path]) -> list[BenchRun | TrackingRun]:
    """Every run of ``folders``, named by folder, a number added where two names clash."""
    runs, seen = [], {}
    for folder in folders:
        base = Path(folder).resolve().name
        seen[base] = seen.get(base, 0) + 1
        runs.append(load_run(folder, base if seen[base] == 1 else f"{base}{seen[base]}"))
    return runs
