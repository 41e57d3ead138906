"""Thresholds from planted null distributions keep the false-positive rate they promise."""

import numpy as np
import pytest

from groundmap.errors import UserError
from groundmap.methods.locate._calibration import (
    Calibration,
    calibrate,
    frame_crops,
    min_null_samples,
    null_crop_scores,
    threshold_at_rate,
)


def exceedance_rate(scores, threshold: float) -> float:
    """Fraction of finite ``scores`` strictly above ``threshold`` (the rate a threshold lets through)."""
    values = np.asarray(scores, float).ravel()
    values = values[np.isfinite(values)]
    return float((values > threshold).mean()) if len(values) else 0.0


@pytest.mark.parametrize("rate", [0.01, 0.05])
def test_threshold_keeps_the_rate_on_fresh_null_samples(rate):
    rng = np.random.default_rng(0)
    null = rng.normal(0.30, 0.05, 5000)
    t = threshold_at_rate(null, rate)
    # the normal quantile (z = 2.326 at 1 %, 1.645 at 5 %)
    z = {0.01: 2.326, 0.05: 1.645}[rate]
    assert t == pytest.approx(0.30 + z * 0.05, abs=0.01)
    assert exceedance_rate(null, t) <= rate
    fresh = rng.normal(0.30, 0.05, 20000)
    assert exceedance_rate(fresh, t) == pytest.approx(rate, abs=0.4 * rate)
    true_matches = rng.normal(0.70, 0.05, 1000)
    assert exceedance_rate(true_matches, t) == 1.0


def test_threshold_is_an_unbiased_order_statistic():
    null = np.arange(1.0, 101.0)            # 100 samples: a new one beats the k-th highest w.p. k/101
    assert threshold_at_rate(null, 0.01) == 100.0
    assert threshold_at_rate(null, 0.02) == 99.0
    assert threshold_at_rate(np.arange(1.0, 300.0), 0.01) == 297.0   # n = 299: 3/300 = 1 %
    assert threshold_at_rate(np.append(null, [np.nan, np.inf]), 0.01) == 100.0


def test_too_few_samples_or_bad_rate_is_a_clear_error():
    assert min_null_samples(0.01) == 100
    with pytest.raises(UserError, match="only 50 null samples.*at least 100"):
        threshold_at_rate(np.zeros(50), 0.01)
    assert threshold_at_rate(np.arange(50.0), 0.01, min_samples=20) == 49.0
    assert threshold_at_rate(np.arange(50.0), 0.1) == 45.0   # k = ⌊0.1·51⌋ − 1 = 4 lie above
    with pytest.raises(UserError, match="rate"):
        threshold_at_rate(np.zeros(500), 0.0)


def test_calibration_summary_round_trips():
    rng = np.random.default_rng(1)
    cal = calibrate(rng.uniform(0, 1, 400), 0.01)
    assert cal.samples == 400 and 0.0 < cal.null_median < cal.threshold <= cal.null_max
    assert Calibration.from_dict(cal.to_dict()) == cal
    assert cal.passes(cal.threshold + 1e-9) and not cal.passes(cal.threshold)


def test_frame_crops_know_where_their_centres_lie_in_the_map():
    rng = np.random.default_rng(2)
    gray_map = rng.uniform(0, 255, (300, 400)).astype(np.float32)
    placements = np.array([[99.5, 79.5, 0.0], [249.5, 149.5, np.pi / 2], [np.nan, np.nan, np.nan]])
    frames = [gray_map[30:130, 40:160], np.rot90(gray_map[90:210, 200:300], k=1), np.zeros((100, 120))]
    # frame 1 is turned a quarter: its pixel (u, v) shows map (249.5 − (v − 49.5), 149.5 + (u − 59.5))
    crops = frame_crops(frames, placements, (30, 40), 60, seed=3)
    assert len(crops) == 60
    for crop, (cx, cy) in crops:
        x0, y0 = round(cx - 19.5), round(cy - 14.5)
        turned = round(cx - 14.5), round(cy - 19.5)
        assert ((crop == gray_map[y0:y0 + 30, x0:x0 + 40]).all()
                or (np.rot90(crop, k=-1) == gray_map[turned[1]:turned[1] + 40, turned[0]:turned[0] + 30]).all())
    again = frame_crops(frames, placements, (30, 40), 60, seed=3)
    assert all((a[0] == b[0]).all() and a[1] == b[1] for a, b in zip(crops, again))
    with pytest.raises(UserError, match="do not fit"):
        frame_crops(frames, placements, (130, 40), 1)


def _frames_in_a_row(count: int, shape: tuple[int, int], *, seed: int):
    """``count`` random gray frames of ``shape`` and their placements side by side along x, unturned."""
    rng = np.random.default_rng(seed)
    frames = [rng.uniform(0, 255, shape).astype(np.float32) for _ in range(count)]
    h, w = shape
    placements = np.column_stack([np.arange(count) * (w + 10.0) + w / 2 + 5, np.full(count, h + 30.0),
                                  np.zeros(count)])
    return frames, placements


def test_whole_frame_null_crops_are_distinct_frames_or_refused():
    """A whole-frame crop has one position: drawn with repeats, 100 "samples" of 31 frames were 31."""
    frames, placements = _frames_in_a_row(12, (20, 30), seed=4)
    crops = frame_crops(frames, placements, (20, 30), 12, seed=1)
    assert sorted(c[1][0] for c in crops) == sorted(placements[:, 0])   # every frame once
    with pytest.raises(UserError, match="whole-frame null queries asked of only 12"):
        frame_crops(frames, placements, (20, 30), 13)


def test_null_scores_scored_in_parts_add_up_to_the_whole_sample():
    frames, placements = _frames_in_a_row(6, (40, 50), seed=5)

    def score(crop, centre):
        return float(crop.mean()) + centre[0]

    whole = null_crop_scores(score, frames, placements, (20, 25), 50, seed=2)
    parts = [null_crop_scores(score, frames, placements, (20, 25), 50, seed=2, part=slice(a, a + 20))
             for a in (0, 20, 40)]
    assert sum(parts, []) == whole and len(whole) == 50


def _tiled_floor(rng, rows: int, cols: int, prints: int | None, tile: int = 100) -> np.ndarray:
    """A laminate-like floor: tiles drawn from a few prints (None: every tile unique), each with its own wear."""
    import cv2

    blur = lambda a: cv2.GaussianBlur(a.astype(np.float32), (0, 0), 1.5)  # noqa: E731
    designs = [blur(rng.standard_normal((tile, tile))) for _ in range(prints or rows * cols)]
    pick = (lambda k: designs[int(rng.integers(prints))]) if prints else (lambda k: designs[k])
    floor = np.block([[pick(r * cols + c) for c in range(cols)] for r in range(rows)])
    floor = floor + 0.5 * blur(rng.standard_normal(floor.shape))
    return (128 + 40 * floor / floor.std()).astype(np.float32)


@pytest.mark.parametrize("prints", [None, 4])
def test_located_threshold_from_false_places_holds_on_unmapped_floor(prints):
    """Map crops matched away from their true place set a threshold that unmapped floor rarely beats,
    also when the floor repeats a few prints (which mirrored crops would not model)."""
    from groundmap.methods.core._search import MapSearcher
    from groundmap.methods.locate._robust import overlapping_placements

    rng = np.random.default_rng(4)
    floor = _tiled_floor(rng, 4, 10, prints)
    gray_map = floor[:, :600]                 # the surveyed part; floor[:, 600:] was never mapped
    features = lambda g: g - g.mean()         # noqa: E731 - zero-mean gray, a simple feature
    searcher = MapSearcher(features(gray_map))

    def score(gray, away_from=None):
        template = features(gray)
        exclude = None if away_from is None else overlapping_placements(away_from, template.shape)
        return searcher.locate(template, coarse=False, exclude=exclude).score

    placements = np.array([[x, y, 0.0] for x in (80.0, 300.0, 520.0) for y in (60.0, 200.0, 340.0)])
    frames = [gray_map[int(y) - 60:int(y) + 60, int(x) - 80:int(x) + 80] for x, y, _ in placements]
    placements[:, :2] -= 0.5                   # those windows' centres
    cal = calibrate(null_crop_scores(score, frames, placements, (60, 80), 100, seed=1), 0.05)
    assert cal.samples == 100
    on_map = [score(gray_map[y:y + 60, x:x + 80]) for x, y in rng.integers(0, [520, 340], (20, 2))]
    off_map = [score(floor[y:y + 60, x:x + 80]) for x, y in rng.integers(0, [320, 340], (100, 2)) + [600, 0]]
    assert min(on_map) > cal.threshold
    assert exceedance_rate(off_map, cal.threshold) <= 0.12
