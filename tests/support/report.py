"""What the report tests share: the tables of a site page read back from its HTML, and a small run."""

from __future__ import annotations

from html.parser import HTMLParser
from pathlib import Path

import pandas as pd

from support.paths import REPO

RESULTS = REPO / "results"


class _Tables(HTMLParser):
    """Collects every ``<table id=...>`` as a list of rows of cell texts (header row first)."""

    def __init__(self):
        super().__init__()
        self.tables: dict[str, list[list[str]]] = {}
        self._table = self._row = self._cell = None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "table" and "id" in attrs:
            self._table = self.tables.setdefault(attrs["id"], [])
        elif tag == "tr" and self._table is not None:
            self._row = []
            self._table.append(self._row)
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "table":
            self._table = self._row = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def page_tables(page: Path) -> dict[str, list[list[str]]]:
    """``{table id: rows}`` of a site page, each row the cells' texts as shown."""
    parser = _Tables()
    parser.feed(page.read_text())
    return parser.tables


def as_dicts(rows: list[list[str]]) -> list[dict[str, str]]:
    """A table's rows keyed by its header."""
    return [dict(zip(rows[0], row)) for row in rows[1:]]


def shown(value) -> str:
    """How the site shows a number it read (as stored; None as an en dash)."""
    return "–" if value is None else repr(value) if isinstance(value, float) else str(value)


def small_run(folder: Path, methods=("gray9", "i20_ratio"), provenance: dict | None = None) -> pd.DataFrame:
    """A bench run of the committed default trials cut to ``methods``, its summary written by the
    bench's own writer; returns the trials."""
    from groundmap.bench._tables import write_tables

    trials = pd.read_csv(RESULTS / "default" / "trials.csv")
    trials = trials[trials["method"].isin(methods)].reset_index(drop=True)
    folder.mkdir(parents=True, exist_ok=True)
    trials.to_csv(folder / "trials.csv", index=False)
    write_tables(folder, trials, 10.0, provenance=provenance)
    return trials
