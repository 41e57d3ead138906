"""``groundmap report``: a static site of one or more run folders."""

from __future__ import annotations

import sys
from pathlib import Path

from ._options import add_out_option, add_quiet_option


def register(subparsers) -> None:
    """Add the ``report`` sub-command."""
    p = subparsers.add_parser(
        "report", help="write a static results site (HTML, plots, tables as CSV and LaTeX) of run folders",
        description="Read run folders written by groundmap bench (one dataset, several, or --suite) and "
                    "groundmap tracking-table, and write a site into SITE: an index of floors x methods, a "
                    "page per floor, per method and per tracked drive, each saying which commit, machine, "
                    "packages and command made its numbers. It opens from the file system (no server).")
    p.add_argument("runs", type=Path, nargs="+", metavar="RESULTS", help="run folders, e.g. results/default "
                   "results/suite results/tracking")
    add_out_option(p, metavar="SITE", help="the site's folder (e.g. results/site)")
    p.add_argument("--screenshot", type=Path, metavar="PNG",
                   help="also save a picture of the index as headless Chromium draws it (needs chromium: "
                        "make browser)")
    add_quiet_option(p, help="no line per page written")
    p.set_defaults(func=report_command)


def report_command(args) -> int:
    from ..bench.report._chromium import find_chromium
    from ..bench.report._site import build_site
    from ..errors import UserError

    if args.screenshot is not None and find_chromium() is None:
        raise UserError("--screenshot: no Chromium found (chromium on PATH, or GROUNDMAP_CHROMIUM); install it "
                        "with `make browser`, or leave --screenshot out")
    pages = build_site(args.runs, args.out, progress=None if args.quiet else
                       (lambda line: print(line, file=sys.stderr)))
    if args.screenshot is not None:
        from ..bench.report._chromium import screenshot

        screenshot(args.out / "index.html", args.screenshot)
    shot = f", {args.screenshot}" if args.screenshot is not None else ""
    print(f"report: {len(pages)} pages -> {args.out / 'index.html'}{shot}", file=sys.stderr)
    return 0
