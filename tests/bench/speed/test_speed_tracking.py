"""The hypothesis tracker timed on a recorded drive (``groundmap speed``'s tracking row)."""

from __future__ import annotations

from groundmap import methods
from groundmap.bench.speed._tracking import drive_for, time_drive
from groundmap.datasets._session import Session
from groundmap.methods import GroundMap
from support.tracking import drive  # noqa: F401  (the recorded drive fixture)


def test_the_tracker_is_timed_frame_by_frame_on_the_drive(drive):  # noqa: F811
    folder, frames = drive
    gmap = GroundMap.load(folder / "floor.gmap")
    timing = time_drive(methods.get(gmap.method, **gmap.config), gmap, folder / "drive.mcap")
    assert timing["frames"] == len(frames) and timing["confident_pct"] >= 80.0
    assert 0 < timing["median_ms"] <= timing["p99_ms"] and timing["frames_per_s"] > 0


def test_a_survey_that_names_no_floor_has_no_drive(tmp_path):
    assert drive_for(tmp_path / "survey.mcap", Session([], 1.25, "survey", {})) is None
