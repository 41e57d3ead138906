"""``groundmap tracking-table``: the hypothesis tracker on simulated drives, a row per floor (:mod:`bench._tracking_table`)."""

from __future__ import annotations

import json
from pathlib import Path

from ..bench._tracking_table import (
    DEFAULT_DATA,
    DEFAULT_FLOOR,
    DEFAULT_OUT,
    TOLERANCE_MM,
    TRACKING_SECONDS,
    suite_floors,
    tracking_table,
)
from ._options import add_force_option, add_json_option, add_out_option, add_quiet_option, positive


def register(subparsers) -> None:
    """Add the ``tracking-table`` sub-command."""
    t = subparsers.add_parser(
        "tracking-table", help="the hypothesis tracker on simulated drives: a table per floor",
        description="Record (when missing) a grid survey and a 30 Hz tracking drive per floor (odometry drift, a "
                    "stop, a turn on the spot, a fast smeared stretch, a run along the map's edge with 30 % of the "
                    "view past it, an excursion off the map, one kidnap), "
                    "build each map with the default method, follow the drive with odometry and report per "
                    f"floor: % of on-map frames after the first fix within {TOLERANCE_MM:g} mm, confident frames "
                    f"more than {TOLERANCE_MM:g} mm off, frames to recover after the kidnap and the excursion, "
                    "the spans that miss, the tracker's ms per frame and frames/s, and a picture per drive.")
    t.add_argument("--floors", default=",".join(suite_floors()),
                   help=f"comma-separated floors: {DEFAULT_FLOOR} (the default dataset's parquet) and the "
                        "suite's floors (default: all of them)")
    t.add_argument("--seconds", type=positive, default=TRACKING_SECONDS,
                   help=f"length of each drive (default: {TRACKING_SECONDS})")
    t.add_argument("--data", type=Path, default=DEFAULT_DATA,
                   help=f"where the recordings and maps are kept, one folder per floor (default: {DEFAULT_DATA})")
    add_out_option(t, required=False, default=DEFAULT_OUT, help=f"results folder (default: {DEFAULT_OUT})")
    add_force_option(t, help="overwrite the results in --out")
    add_json_option(t, help="print the rows as JSON")
    add_quiet_option(t)
    t.set_defaults(func=tracking_table_command)


def tracking_table_command(args) -> int:
    floors = [f.strip() for f in args.floors.split(",") if f.strip()]
    rows, table = tracking_table(floors, seconds=args.seconds, data=args.data, out=args.out, force=args.force,
                                 quiet=args.quiet)
    print(json.dumps(rows, indent=1) if args.json else table)
    return 0
