"""Grid or free path: what a session recorded from posed images or a dataset says about its survey.

A set of posed images is a free path (a drive, a dataset's walk) unless the
user says it was taken as a grid of stops, column by column: then
``--grid C×S`` stores the grid's size and the poses give its steps
(:func:`datasets._plan.plan_of`). Guessing a grid from poses is what made a
free-path drive look like a 1 × 16 "grid" of columns.
"""

from __future__ import annotations

import argparse
import re

_GRID = re.compile(r"^\s*(\d+)\s*[x×X*]\s*(\d+)\s*$")


def grid_size(text: str) -> tuple[int, int]:
    """``"9x17"`` or ``"9×17"`` as ``(columns, stops)``, both at least 1 (an argparse type)."""
    match = _GRID.match(text)
    if not match or min(int(match.group(1)), int(match.group(2))) < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not COLUMNSxSTOPS, e.g. 9x17")
    return int(match.group(1)), int(match.group(2))


def add_grid_option(parser: argparse.ArgumentParser, *,
                    help: str = "the frames are a grid of C columns of S stops, taken column by column "
                                "(default: a free path; the map is mosaicked from the poses alone)") -> None:
    """``--grid C×S``: the posed frames are a grid of C columns of S stops (default: a free path)."""
    parser.add_argument("--grid", type=grid_size, default=None, metavar="CxS", help=help)


def path_meta(grid: tuple[int, int] | None) -> dict:
    """The session metadata that says grid (with its ``(columns, stops)``) or, for None, a free path."""
    if grid is None:
        return {"path": "free"}
    columns, stops = grid
    return {"path": "grid", "grid": {"columns": columns, "stops": stops}}


def check_grid_count(grid: tuple[int, int] | None, frames: int, where: str) -> None:
    """Refuse ``--grid C×S`` for a session of another number of frames, before anything is written."""
    from ..errors import UserError

    if grid is not None and grid[0] * grid[1] != frames:
        raise UserError(f"--grid {grid[0]}x{grid[1]}: is {grid[0] * grid[1]} stops but {where} has {frames} "
                        "frames; give the grid they were taken on, or leave --grid out (a free path)")
