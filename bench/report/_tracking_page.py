"""A tracked drive's page: its row of the tracking table, the trajectory over the mosaic, the error
over time with the drive's events, frames/s and p99.

The trajectory is the run's own picture (``<floor>.png``, drawn by
``groundmap tracking-table`` over the map's mosaic); the error over time
and the events come from ``tracking.json`` where the run recorded them.
"""

from __future__ import annotations

import os
from pathlib import Path

from . import _charts as charts
from ._html import image, missing
from ._pages import Page, tracking_page
from ._runs import TrackingRun
from ._tables import Table

#: The row's fields shown in the table, in order, with their headings.
FIELDS = {"method": "method", "frames": "frames", "first_fix": "first fix (frame)",
          "within_10mm_pct": "within 10 mm after the first fix %", "confident_pct": "confident %",
          "confident_errors": "confident errors", "max_confident_error_mm": "max confident error mm",
          "median_error_mm": "median error mm", "ellipse95_pct": "truth inside the 95 % ellipse %",
          "kidnap_frame": "kidnap frame", "frames_to_recover": "frames to recover after the kidnap",
          "frames_to_recover_off_map": "frames to recover after the excursion", "lost_frames": "lost frames",
          "frames_per_s": "frames/s", "tracker_ms_median": "ms per frame, median",
          "tracker_ms_p99": "ms per frame, p99"}


def _events(row: dict) -> list[dict]:
    """The drive's events as spans of frames (a one-frame event, a kidnap, is a span of one)."""
    spans = []
    for event in row.get("events") or []:
        first = event.get("first_frame", event.get("frame"))
        last = event.get("last_frame", first)
        if first is not None:
            spans.append({"kind": event["kind"], "first": first, "last": last + 1})
    return spans


def build(run: TrackingRun, row: dict, out: Path) -> Page:
    """The page of one drive (a row of ``tracking.json``)."""
    floor = row["floor"]
    page = Page(tracking_page(run.name, floor), f"Tracking: the {floor} drive ({run.name})",
                [(str(run.folder), run.provenance)])
    page.table(Table("drive", f"The {floor} drive", ["figure", "value"],
                     [[heading, row.get(key)] for key, heading in FIELDS.items()],
                     "frames/s and ms are valid only from a run on an otherwise idle machine."))
    spans = [[s["first"], s["last"], s["frames"], ", ".join(s["near"]) or "no event",
              ", ".join(f"{k} {v}" for k, v in s["answers"].items())] for s in row.get("missed_spans", [])]
    page.table(Table("missed", "Spans of scored frames not within the tolerance",
                     ["first frame", "last frame", "frames", "near", "answers"], spans))
    page.heading("The error over time")
    if row.get("error_mm"):
        points = [{"frame": k, "error_mm": max(e, 0.01)} for k, e in enumerate(row["error_mm"]) if e is not None]
        page.plot("errors", charts.tracking_errors(points, _events(row), run.data.get("tolerance_mm", 10.0)),
                  "Error of each frame's answer (frames without an answer left out), the drive's events shaded",
                  "The dashed line is the tolerance. Hover for a frame's error or an event.")
    else:
        page.add(missing("error per frame and the drive's events", "this tracking.json predates their "
                                                                    "recording; groundmap tracking-table writes them"))
    page.heading("The trajectory over the mosaic")
    picture = run.folder / f"{floor}.png"
    if picture.exists():
        page.add(image(os.path.relpath(picture, out), f"{floor}: the true path, red where no right pose was "
                                                      "vouched for; green the confident right poses, magenta "
                                                      "wrong ones"))
    else:
        page.add(missing("trajectory picture", f"{picture.name} is not in the run folder"))
    return page
