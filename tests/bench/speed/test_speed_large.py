"""groundmap speed --large: the floors' plans, turned crops that keep their truth, the targets' reading."""

import numpy as np
import pytest

from groundmap.bench.speed._large import format_large, large_targets, plan_for_side, surveyed_m2
from groundmap.bench.speed._large_locate import turned_crop
from groundmap.errors import UserError


def test_a_side_gives_the_thesis_steps_over_the_floor():
    assert (plan_for_side(10).columns, plan_for_side(10).stops) == (36, 70)
    assert (plan_for_side(5).columns, plan_for_side(5).stops) == (18, 35)
    assert surveyed_m2(plan_for_side(10)) == pytest.approx(98.8, abs=0.1)
    with pytest.raises(UserError, match="--large-sides 0.5"):
        plan_for_side(0.5)


def test_a_turned_crop_keeps_the_centre_of_the_frame():
    frame = np.random.default_rng(0).integers(0, 255, (240, 320), dtype=np.uint8)
    straight = frame[60:180, 80:240]
    assert np.array_equal(turned_crop(frame, (120, 160), 0.0), straight)
    assert np.array_equal(turned_crop(frame, (120, 160), 180.0), straight[::-1, ::-1])


def _row(name, area, global_ms, **over):
    kind = {"ms": global_ms, "right": 1.0, "search_right": 1.0, "false": 0}
    row = {"floor": name, "area_m2": area, "tiles": 256, "build_s": 100.0, "build_peak_mb": 1500.0, "locate_peak_mb": 700.0,
           "map_mb": 500.0, "first_global_s": 2.0, "global": dict(kind), "any_heading": {**kind, "ms": 40.0},
           "tracking": {**kind, "ms": 1.0, "tile_reads": 12}}
    row.update(over)
    return row


def test_the_targets_are_read_on_the_largest_floor_and_the_growth_per_doubled_side():
    rows = [_row("default", 6.0, 5.0), _row("5 m", 25.0, 10.0), _row("10 m", 100.0, 19.0)]
    targets = {t["target"].split(" (5")[0]: t for t in large_targets(rows)}
    assert targets["global ms (map heading)"]["measured"] == 19.0 and not targets["global ms (map heading)"]["met"]
    assert targets["global ms (any heading)"]["met"] and targets["build peak GB"]["met"]
    growth = targets["global ms growth per doubled side"]
    assert growth["measured"] == pytest.approx(1.9) and growth["met"]
    rows[-1]["global"]["ms"] = 30.0
    rows[-1]["tracking"]["false"] = 1
    targets = {t["target"].split(" (5")[0]: t for t in large_targets(rows)}
    assert not targets["global ms growth per doubled side"]["met"] and not targets["false locations"]["met"]
    text = format_large({"rows": rows, "targets": large_targets(rows), "method": "m", "repeat": 3, "crop": "120x160",
                         "tracking_radius_px": 10.0, "tolerance_mm": 10.0, "load_average_end": 1.0, "seconds": 5.0,
                         "machine": {"cpu_model": "cpu", "cpus": 2, "load_average": 1.0}})
    assert "| 10 m | 100 |" in text and "| 12 (256) |" in text and "NOT met" in text
