"""The tracking table's figures, from planted steps against planted truth."""

from __future__ import annotations

import numpy as np

from groundmap.bench.tracking_table import WARM_UP_FRAMES, kidnap_frame, score_run
from groundmap.datasets.session import Pose
from groundmap.methods import Estimate, GroundMap
from groundmap.methods.tracking.run import TrackSummary
from groundmap.methods.tracking.tracker import LOST, TRACK, Step


def planted_map() -> GroundMap:
    """A map whose pixels are floor millimetres (1 mm per px, no rotation)."""
    placements = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [0.0, 100.0, 0.0]])
    return GroundMap(features=np.zeros((4, 4), np.float32), gray=np.zeros((4, 4), np.uint8), placements=placements,
                     frame_poses=placements * [0.001, 0.001, 1.0], frame_size=(4, 4), mm_per_px=1.0, method="x")


def test_the_figures_count_what_the_tracker_reported():
    n, kidnap = WARM_UP_FRAMES + 70, WARM_UP_FRAMES + 40
    truth = [Pose(0.001 * k, 0.0, 0.0) for k in range(n)]
    summary = TrackSummary()
    for k in range(n):
        off = 0.0
        if kidnap <= k < kidnap + 3:     # three frames 50 mm off, the first of them (wrongly) confident
            off = 50.0
        lost = k == kidnap + 3           # then one frame lost
        estimate = Estimate.not_located() if lost else Estimate(k + off, 0.0, 0.0, 0.99, 0.5, True)
        confident = not lost and (off == 0.0 or k == kidnap) and not kidnap < k <= kidnap + 5
        summary.add(Step(estimate, LOST if lost else TRACK, False, None, 0.002, confident=confident), None)
    row = score_run(summary, truth, planted_map(), kidnap)
    assert row["frames"] == n and row["within_10mm_pct"] == round(100 * (n - WARM_UP_FRAMES - 4) / (n - WARM_UP_FRAMES), 2)
    assert row["confident_errors"] == 1 and row["max_confident_error_mm"] == 50.0
    assert row["frames_to_recover"] == 6 and row["lost_frames"] == 1 and row["tracker_locate_ms"] == 2.0


def test_the_kidnap_frame_comes_from_the_drive_events():
    assert kidnap_frame({"events": [{"kind": "stop", "first_frame": 3}, {"kind": "kidnap", "frame": 812}]}) == 812
    assert kidnap_frame({}) is None
