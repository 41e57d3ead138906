"""The tracking table's figures, from planted steps against planted truth."""

from __future__ import annotations

import json

import numpy as np

from groundmap.bench import _tracking_table as tracking_table
from groundmap.bench._tracking_table import kidnap_frame, score_run
from groundmap.cli import _main as cli
from groundmap.datasets._session import Pose
from groundmap.datasets.synthetic import _dataset as synthetic_dataset
from groundmap.methods import Estimate, GroundMap
from groundmap.methods.tracking._run import TrackSummary
from groundmap.methods.tracking._tracker import LOST, TRACK, Step


def planted_map() -> GroundMap:
    """A map whose pixels are floor millimetres (1 mm per px, no rotation)."""
    placements = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [0.0, 100.0, 0.0]])
    return GroundMap(features=np.zeros((4, 4), np.float32), gray=np.zeros((4, 4), np.uint8), placements=placements,
                     frame_poses=placements * [0.001, 0.001, 1.0], frame_size=(4, 4), mm_per_px=1.0, method="x")


def planted_run():
    """A 100-frame run with a kidnap at 60 and frames 30-39 off the map: summary, truth, map, meta."""
    n, fix, kidnap, off = 100, 5, 60, (30, 39)
    truth = [Pose(0.001 * k, 0.0, 0.0) for k in range(n)]
    summary = TrackSummary()
    for k in range(n):
        off_by = 50.0 if kidnap <= k < kidnap + 3 else 0.0   # three frames 50 mm off, the first (wrongly) confident
        lost = k == kidnap + 3 or k < fix                     # lost before the first fix and once after the kidnap
        confident = not lost and (off_by == 0.0 or k == kidnap) and not kidnap < k <= kidnap + 5
        confident = confident and not off[0] <= k <= off[1] + 2   # off the map, and two frames to come back
        estimate = (Estimate.not_located() if lost else
                    Estimate(k + off_by, 0.0, 0.0, 0.99, 0.5, verdict="located" if confident else "not_found"))
        summary.add(Step(estimate, LOST if lost else TRACK, False, None, 0.002, confident=confident), None)
    meta = {"events": [{"kind": "kidnap", "frame": kidnap}], "off_map_frames": [list(off)]}
    return summary, truth, planted_map(), meta


def test_the_figures_count_what_the_tracker_reported():
    n, fix, kidnap, off = 100, 5, 60, (30, 39)
    row = score_run(*planted_run())
    scored = n - fix - (off[1] - off[0] + 1)                  # from the first fix, off-map frames not counted
    missed = 2 + 6                                            # two frames back on the map, six after the kidnap
    assert row["frames"] == n and row["first_fix"] == fix and row["off_map_frames"] == 10
    assert row["within_10mm_pct"] == round(100 * (scored - missed) / scored, 2)
    assert row["confident_errors"] == 1 and row["max_confident_error_mm"] == 50.0
    assert row["frames_to_recover"] == 6 and row["frames_to_recover_off_map"] == 2 and row["lost_frames"] == fix + 1
    assert [(s["first"], s["last"]) for s in row["missed_spans"]] == [(40, 41), (60, 65)]
    assert row["missed_spans"][1]["answers"] == {"located": 1, "lost": 1, "not_found": 4}
    assert "kidnap" in row["missed_spans"][1]["near"] and row["tracker_ms_median"] == 2.0


def test_the_kidnap_frame_comes_from_the_drive_events():
    assert kidnap_frame({"events": [{"kind": "stop", "first_frame": 3, "last_frame": 9},
                                    {"kind": "kidnap", "frame": 812}]}) == 812
    assert kidnap_frame({}) is None


def test_ctrl_c_on_the_second_floor_keeps_the_first_floor_s_table_whole_and_exits_130(tmp_path, monkeypatch, capsys):
    def track(name, recipe, folder, **kw):
        if name == "terrazzo":
            raise KeyboardInterrupt
        return {"floor": name, "method": "x", **score_run(*planted_run())}

    monkeypatch.setattr(tracking_table, "track_floor", track)
    out = tmp_path / "tt"
    assert cli.main(["tracking-table", "--floors", "parquet,terrazzo", "--seconds", "40", "--out", str(out)]) == 130
    assert [r["floor"] for r in json.loads((out / "tracking.json").read_text())["rows"]] == ["parquet"]
    assert "| parquet | 100 |" in (out / "tracking.md").read_text()
    assert sorted(p.name for p in out.iterdir()) == [".tracking.lock", "tracking.json", "tracking.md"]
    assert capsys.readouterr().err.splitlines()[-1] == "groundmap: interrupted"


def test_ctrl_c_while_a_floor_is_prepared_exits_130_and_writes_no_table(tmp_path, monkeypatch, capsys):
    def stopped(*args, **kwargs):   # the floor's recording, stopped by Ctrl-C
        raise KeyboardInterrupt

    monkeypatch.setattr(synthetic_dataset, "record_dataset", stopped)
    out = tmp_path / "tt"
    assert cli.main(["tracking-table", "--floors", "parquet", "--seconds", "40", "--out", str(out),
                 "--data", str(tmp_path / "data")]) == 130
    assert not out.exists() and "Traceback" not in capsys.readouterr().err
