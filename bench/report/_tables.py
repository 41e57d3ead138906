"""A table of the site: shown as HTML (sortable by its headers), and written beside the page as CSV
and LaTeX with the same values.

A cell holds the value read from the run (a number, text or None) and
optionally a link; the HTML shows the value exactly as the run's JSON or CSV
holds it (None as an en dash), so a number on the site can be checked
against its source.
"""

from __future__ import annotations

import csv
import html
import io
from dataclasses import dataclass, field
from pathlib import Path

EMPTY = "–"


@dataclass(frozen=True)
class Cell:
    """A value, optionally the page it links to and the value it sorts by (default: itself)."""

    value: object
    href: str | None = None
    sort: object = None


@dataclass
class Table:
    """``slug`` names the table's files (``tables/<page>-<slug>.csv``); ``note`` is a sentence below."""

    slug: str
    title: str
    header: list[str]
    rows: list[list] = field(default_factory=list)
    note: str = ""

    def values(self) -> list[list]:
        """The rows as plain values (links dropped)."""
        return [[c.value if isinstance(c, Cell) else c for c in row] for row in self.rows]


def text(value) -> str:
    """How a value is shown: as stored (``86.24``, ``100.0``), None as an en dash."""
    if value is None:
        return EMPTY
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _sort_key(value) -> str:
    return "" if value is None or isinstance(value, bool) else (repr(float(value)) if isinstance(value, (int, float))
                                                                 else str(value))


def _cell_html(cell) -> str:
    value, href, key = (cell.value, cell.href, cell.sort) if isinstance(cell, Cell) else (cell, None, None)
    key = value if key is None else key
    shown = html.escape(text(value))
    if href:
        shown = f'<a href="{html.escape(href)}">{shown}</a>'
    numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
    return f'<td data-sort="{html.escape(_sort_key(key))}"{" class=num" if numeric else ""}>{shown}</td>'


def to_html(table: Table, files: str) -> str:
    """The table as a ``<section>``: title, the table (``id`` = its slug), note and download links;
    ``files`` is the path of its CSV/LaTeX files without extension, relative to the page."""
    head = "".join(f'<th scope="col">{html.escape(h)}</th>' for h in table.header)
    body = "\n".join("<tr>" + "".join(_cell_html(c) for c in row) + "</tr>" for row in table.rows)
    note = f'<p class="note">{html.escape(table.note)}</p>' if table.note else ""
    return (f'<section class="table"><h3>{html.escape(table.title)}</h3>\n'
            f'<table class="sortable" id="{html.escape(table.slug)}"><thead><tr>{head}</tr></thead>\n'
            f'<tbody>\n{body}\n</tbody></table>{note}\n'
            f'<p class="downloads">Download: <a href="{files}.csv">CSV</a> · <a href="{files}.tex">LaTeX</a></p>'
            "</section>")


def to_csv(table: Table) -> str:
    """The table as CSV (empty cells empty)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(table.header)
    writer.writerows([["" if v is None else text(v) for v in row] for row in table.values()])
    return out.getvalue()


_LATEX = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
          "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}


def latex_escape(value: str) -> str:
    """``value`` with LaTeX's special characters escaped."""
    return "".join(_LATEX.get(ch, ch) for ch in value)


def to_latex(table: Table) -> str:
    """The table as a LaTeX ``tabular`` (booktabs rules), first column left, the rest right."""
    spec = "l" + "r" * (len(table.header) - 1)
    lines = [f"% {latex_escape(table.title)}", f"\\begin{{tabular}}{{{spec}}}", "\\toprule",
             " & ".join(latex_escape(h) for h in table.header) + r" \\", "\\midrule"]
    lines += [" & ".join(latex_escape(text(v)) for v in row) + r" \\" for row in table.values()]
    return "\n".join(lines + ["\\bottomrule", "\\end{tabular}", ""])


def write_files(table: Table, stem: Path) -> None:
    """Write ``stem``.csv and ``stem``.tex."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    (stem.parent / f"{stem.name}.csv").write_text(to_csv(table))
    (stem.parent / f"{stem.name}.tex").write_text(to_latex(table))
