"""Thresholds from planted null distributions keep the false-positive rate they promise."""

import numpy as np
import pytest

from datasets.errors import UserError
from methods.calibration import (Calibration, calibrate, calibrate_located, exceedance_rate,
                                 frame_windows, min_null_samples, mirrored_crops, threshold_at_rate)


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


def test_mirrored_crops_are_mirrors_of_survey_windows():
    rng = np.random.default_rng(2)
    images = [rng.integers(0, 255, (40, 50), dtype=np.uint8) for _ in range(3)]
    crops = mirrored_crops(images, (10, 20), 6, seed=3)
    assert len(crops) == 6 and all(c.shape == (10, 20) and c.dtype == np.uint8 for c in crops)
    for k, crop in enumerate(crops):
        unmirrored = crop[:, ::-1] if k % 2 == 0 else crop[::-1, :]
        found = any((np.lib.stride_tricks.sliding_window_view(im, (10, 20)) == unmirrored).all(axis=(2, 3)).any()
                    for im in images)
        assert found
        # and the mirrored crop itself is nowhere in the survey (random texture has no mirror symmetry)
        assert not any((np.lib.stride_tricks.sliding_window_view(im, (10, 20)) == crop).all(axis=(2, 3)).any()
                       for im in images)
    again = mirrored_crops(images, (10, 20), 6, seed=3)
    assert all((a == b).all() for a, b in zip(crops, again))
    with pytest.raises(UserError, match="at least"):
        mirrored_crops(images, (60, 20), 1)


def test_located_threshold_separates_off_map_from_map_queries():
    """Schwartz scores of mirrored map crops set a threshold that real crops pass and unseen floor does not."""
    import cv2

    from methods.search import MapSearcher

    rng = np.random.default_rng(4)
    floor = cv2.GaussianBlur(rng.standard_normal((400, 900)).astype(np.float32), (0, 0), 1.5)
    floor = 128 + 40 * floor / floor.std()
    gray_map = floor[:, :600]                 # the surveyed part; floor[:, 600:] was never mapped
    features = lambda g: g - g.mean()         # noqa: E731 - zero-mean gray, a simple feature
    searcher = MapSearcher(features(gray_map))

    def score_of(gray):
        return searcher.locate(features(gray) - features(gray).mean()).score

    placements = np.array([[x, y, 0.0] for x in (80.0, 300.0, 520.0) for y in (60.0, 200.0, 340.0)])
    assert all(w.shape == (120, 160) for w in frame_windows(gray_map, placements, (120, 160)))
    cal = calibrate_located(score_of, gray_map, placements, (120, 160), (60, 80), rate=0.05, count=60, seed=1)
    assert cal.samples == 60
    on_map = [score_of(gray_map[y:y + 60, x:x + 80]) for x, y in rng.integers(0, [520, 340], (20, 2))]
    off_map = [score_of(floor[y:y + 60, x:x + 80]) for x, y in rng.integers(0, [220, 340], (200, 2)) + [600, 0]]
    assert min(on_map) > cal.threshold
    assert exceedance_rate(off_map, cal.threshold) <= 0.1
