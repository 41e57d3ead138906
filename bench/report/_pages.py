"""A page of the site being made, and how pages are named and written.

A :class:`Page` collects HTML parts, the tables (written beside it as CSV
and LaTeX) and the plots; :func:`write_page` writes the HTML, the tables'
files and the page's data as ``data/<page>.json``.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

from . import _html as html
from ._tables import Table, to_html, write_files


def slug(name: str) -> str:
    """``name`` as a file-name part (letters, digits, ``_`` and ``-``)."""
    return re.sub(r"[^A-Za-z0-9_-]+", "_", name).strip("_") or "x"


def floor_page(key: str) -> str:
    """File name of a floor's page (``key``: run and floor)."""
    return f"floor-{slug(key)}.html"


def method_page(label: str) -> str:
    """File name of a method's page."""
    return f"method-{slug(label)}.html"


def tracking_page(run: str, floor: str) -> str:
    """File name of a tracked drive's page."""
    return f"tracking-{slug(run)}-{slug(floor)}.html"


@dataclass
class Page:
    """One page: ``name`` its file name, ``sources`` the run folders its numbers come from, each with
    its provenance record (None where the run wrote none)."""

    name: str
    title: str
    sources: list[tuple[str, dict | None]]
    parts: list[str] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    plots: dict[str, dict] = field(default_factory=dict)

    @property
    def stem(self) -> str:
        return self.name.removesuffix(".html")

    def heading(self, text: str, note: str = "") -> None:
        """A section heading and, optionally, a sentence below it."""
        self.parts.append(f"<h2>{html.esc(text)}</h2>" + (f'<p class="note">{html.esc(note)}</p>' if note else ""))

    def table(self, table: Table) -> None:
        """Show ``table`` here; its CSV and LaTeX go to ``tables/<page>-<slug>``."""
        table.slug = slug(table.slug)
        self.tables.append(table)
        self.parts.append(to_html(table, f"tables/{self.stem}-{table.slug}"))

    def plot(self, name: str, spec: dict, title: str, note: str = "") -> None:
        """Show a plot (a Vega-Lite ``spec``) here."""
        name = slug(name)
        self.plots[name] = spec
        self.parts.append(html.chart(name, spec, title, note))

    def add(self, part: str) -> None:
        """Any other HTML part (a picture, a list of links, a note)."""
        self.parts.append(part)


def write_page(out: Path, page: Page) -> Path:
    """Write the page, its tables' CSV and LaTeX, and ``data/<page>.json``; return the HTML's path."""
    for table in page.tables:
        write_files(table, out / "tables" / f"{page.stem}-{table.slug}")
    data = {"title": page.title, "sources": [{"folder": f, "provenance": p} for f, p in page.sources],
            "tables": {t.slug: {"title": t.title, "header": t.header, "rows": t.values()} for t in page.tables},
            "plots": {name: spec.get("datasets", {}) for name, spec in page.plots.items()}}
    (out / "data").mkdir(parents=True, exist_ok=True)
    data_file = f"data/{page.stem}.json"
    (out / data_file).write_text(json.dumps(data, separators=(",", ":"), default=str) + "\n")
    blocks = "\n".join(html.provenance_block(record, folder) for folder, record in page.sources)
    text = html.page(page.title, page.parts, provenance=blocks, data_file=data_file)
    path = out / page.name
    path.write_text(text)
    return path
