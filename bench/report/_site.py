"""Write the whole site: the index, a page per floor, per method and per tracked drive, the assets.

The site is static (HTML, CSS, the plotting library's JS, each page's data
as JSON and each table as CSV and LaTeX beside it) and opens from the file
system; pictures are the runs' own PNGs, linked by relative path.
"""

from __future__ import annotations

from pathlib import Path

from . import _floor_page as floor_page
from . import _index_page as index_page
from . import _method_page as method_page
from . import _tracking_page as tracking_page
from ._html import write_assets
from ._pages import write_page
from ._runs import BenchRun, TrackingRun, load_runs

#: What a site writes besides its assets (removed before a site is written again).
SITE_FILES = ("index.html", "floor-*.html", "method-*.html", "tracking-*.html", "tables/*.csv", "tables/*.tex",
              "data/*.json")


def build_site(folders: list[Path], out: Path, progress=None) -> list[Path]:
    """Write the site of the run ``folders`` into ``out``; return the pages written.

    Parameters
    ----------
    folders : list of Path
        Run folders (see :func:`bench.report._runs.load_run`).
    out : Path
        The site's folder (made if missing). The pages, tables and data files of a site
        written there before are removed first, so a floor or drive the runs no longer hold
        leaves no page behind; other files are left alone.
    progress : callable, optional
        Called with a line per page, for a long site.
    """
    runs = load_runs(folders)
    benches = [r for r in runs if isinstance(r, BenchRun)]
    trackings = [r for r in runs if isinstance(r, TrackingRun)]
    methods = list(dict.fromkeys(m for r in benches for f in r.floors for m in f.methods))
    suites = [r for r in benches if r.kind == "suite"]
    crop = suites[0].summary["crop"] if suites else None
    out.mkdir(parents=True, exist_ok=True)
    for old in [p for pattern in SITE_FILES for p in out.glob(pattern)]:
        old.unlink()
    write_assets(out)
    pages = [index_page.build(benches, trackings, methods)]
    pages += [floor_page.build(run, floor, out, crop) for run in benches for floor in run.floors]
    pages += [method_page.build(benches, label, crop) for label in methods]
    pages += [tracking_page.build(run, row, out) for run in trackings for row in run.data["rows"]]
    written = []
    for page in pages:
        written.append(write_page(out, page))
        if progress:
            progress(f"report: {written[-1]}")
    return written
