"""The beyond-the-thesis variants: global mosaic, robust yaw-refined locate, decided ``located``."""

from __future__ import annotations

import numpy as np
import pytest

from groundmap import methods
from groundmap.errors import UserError
from groundmap.methods import GroundMap
from groundmap.methods.locate._robust import warp_view
from groundmap.methods.plugins._schwartz_threshold import shape_label
from support.surveys import make_survey, make_texture

SHAPE = (120, 160)
# The threshold rule with few null samples keeps the test fast; 20 at 20 % is the same order-statistic
# rule as 100 at 1 %. Without the any-heading stage: at 20 % false locations its extra global search
# would locate one of three off-map crops about as often as not.
FAST = dict(located_rule="threshold", calibrate_shapes=(SHAPE,), null_queries=20, false_location_rate=0.2,
            null_frame_step=2, any_heading=False)


@pytest.fixture(scope="module")
def survey():
    return make_survey(columns=3, stops=5, seed=3)


@pytest.fixture(scope="module")
def built(survey):
    """The default variant as registered: its located rule is the mirrored-query null."""
    method = methods.get("i20_ratio_global")
    return survey, method, method.build_map(survey.session)


@pytest.fixture(scope="module")
def calibrated(survey):
    """The same variant deciding by a threshold calibrated on null crops."""
    method = methods.get("i20_ratio_global", **FAST)
    return survey, method, method.build_map(survey.session)


def _truth_offset(survey, gmap):
    """Map pixel of texture pixel (0, 0): the mosaic's frame of reference against the planted one."""
    return np.nanmedian(gmap.placements[:, :2] - survey.true_centres(), axis=0)


def test_global_placements_match_planted_truth(built):
    survey, _, gmap = built
    error = gmap.placements[:, :2] - survey.true_centres() - _truth_offset(survey, gmap)
    assert np.abs(error).max() < 1.0


def test_planted_yaw_and_place_are_recovered(built):
    survey, method, gmap = built
    offset = _truth_offset(survey, gmap)
    h, w = SHAPE
    for k, (x, y, yaw_deg) in enumerate(((300, 150, 1.3), (420, 260, -1.7), (250, 300, 0.0))):
        view = survey.crop(x - 20, y - 20, h + 40, w + 40).astype(np.float32)
        turned = warp_view(view, np.radians(yaw_deg))[20:20 + h, 20:20 + w]
        est = method.locate(gmap, np.clip(turned, 0, 255).astype(np.uint8))
        assert est.located
        assert abs(np.degrees(est.yaw) - yaw_deg) < 0.2, k
        cx, cy = x + (w - 1) / 2.0 + offset[0], y + (h - 1) / 2.0 + offset[1]
        assert np.hypot(est.x_px - cx, est.y_px - cy) < 1.0, k
        assert 0.0 <= est.confidence <= 1.0


@pytest.mark.parametrize("which", ["built", "calibrated"])
def test_off_map_texture_is_not_located(which, request):
    _, method, gmap = request.getfixturevalue(which)
    other = make_texture((400, 400), seed=99)
    verdicts = [method.locate(gmap, other[y:y + SHAPE[0], x:x + SHAPE[1]]).located
                for x, y in ((10, 10), (200, 60), (90, 250))]
    assert not any(verdicts)


def test_the_distinct_rule_keeps_no_null_frames_and_answers_whole_frames(built):
    """Nothing is calibrated at build, so a small map answers every query size, whole frames included."""
    survey, method, gmap = built
    assert "null_frames" not in gmap.extras and "located_thresholds" not in gmap.meta
    offset = _truth_offset(survey, gmap)
    h, w = gmap.frame_size
    x, y = 230, 170
    est = method.locate(gmap, survey.crop(x, y, h, w))
    assert est.located
    assert np.hypot(est.x_px - (x + (w - 1) / 2.0 + offset[0]), est.y_px - (y + (h - 1) / 2.0 + offset[1])) < 1.0


def test_a_tracking_window_answer_is_left_to_the_tracker(built):
    """In a window there are no rivals: the first answer stands, located, at its place."""
    survey, method, gmap = built
    offset = _truth_offset(survey, gmap)
    h, w = SHAPE
    x, y = 300, 150
    centre = (x + (w - 1) / 2.0 + offset[0], y + (h - 1) / 2.0 + offset[1])
    est = method.locate(gmap, survey.crop(x, y, h, w), near=(centre[0] + 3, centre[1] - 2), radius_px=10)
    assert est.located and np.hypot(est.x_px - centre[0], est.y_px - centre[1]) < 1.0


def test_save_load_keeps_calibrated_thresholds(calibrated, tmp_path):
    _, method, gmap = calibrated
    saved = gmap.meta["located_thresholds"][shape_label(SHAPE)]
    assert saved["samples"] == FAST["null_queries"]
    gmap.save(tmp_path / "m.gm")
    loaded = GroundMap.load(tmp_path / "m.gm")
    assert loaded.meta["located_thresholds"] == gmap.meta["located_thresholds"]
    assert loaded.extras["null_frames"].dtype == np.uint8
    assert method.located_threshold(loaded, SHAPE) == saved["threshold"]   # read, not recomputed
    reloaded = methods.get("i20_ratio_global", **loaded.config)
    assert reloaded.config == method.config


def test_located_threshold_is_keyed_on_the_locate_time_config(calibrated, monkeypatch):
    """A locate variant (another yaw grid) locates its null samples differently: it calibrates anew
    in the same map; the build's own config reads the saved threshold."""
    _, method, gmap = calibrated
    saved = gmap.meta["located_thresholds"][shape_label(SHAPE)]["threshold"]
    variant = methods.get("i20_ratio_global", **{**gmap.config, "turn_degrees": [-1.0, 0.0, 1.0]})
    assert variant.map_identity() == method.map_identity()           # the same map serves both
    calls = []
    monkeypatch.setattr(type(method), "calibrate", lambda self, g, shape: calls.append(shape) or
                        type("C", (), {"threshold": -1.0})())
    assert method.located_threshold(gmap, SHAPE) == saved and calls == []
    assert variant.located_threshold(gmap, SHAPE) == -1.0 and calls == [SHAPE]


def test_thesis_methods_are_unchanged_and_default_is_the_robust_variant():
    expected = {"gray9": {"coarse_levels": 2}, "gray17": {"coarse_levels": 2}, "log": {"coarse_levels": 1},
                "i20_angle": {"coarse_levels": 2}, "i20_ratio": {"coarse_levels": 2}}
    for name, fields in expected.items():
        c = methods.get(name).config_dict()
        assert (c["mosaic"], c["robust"], c["candidates"], c["stop_search_px"], c["column_search_px"],
                c["min_overlap"]) == ("sequential", False, 4, 16, 24, 0.5)
        assert all(c[k] == v for k, v in fields.items())
    assert methods.DEFAULT_METHOD == "i20_ratio_global"
    for name in ("i20_ratio_global", "log_global", "gray17_global"):
        c = methods.get(name).config
        assert (c.mosaicing.mosaic, c.robust) == ("global", True)
    base = methods.get("i20_ratio").config_dict()
    variant = methods.get("i20_ratio_global")
    assert type(variant) is type(methods.get("i20_ratio")) and variant.name == "i20_ratio_global"
    assert {k for k, v in variant.config_dict().items() if base[k] != v} == {"mosaic", "robust",
                                                                                          "yaw_search", "any_heading"}


def test_too_few_null_queries_is_a_user_error():
    with pytest.raises(UserError):
        methods.get("i20_ratio_global", null_queries=10)


def test_tail_threshold_keeps_the_rate_in_most_calibrations():
    from groundmap.methods.locate._calibration import tail_threshold, threshold_at_rate

    over_tail, over_max = 0, 0
    for seed in range(40):
        z = np.random.default_rng(seed).exponential(0.02, 100)     # planted null: P(z > t) = exp(-t / 0.02)
        scores = -np.expm1(-z)
        for threshold, count in ((tail_threshold(scores, 0.01), "tail"), (threshold_at_rate(scores, 0.01), "max")):
            true_rate = np.exp(np.log1p(-threshold) / 0.02)          # exp(-z_thr / 0.02)
            if true_rate > 0.01:
                over_tail, over_max = over_tail + (count == "tail"), over_max + (count == "max")
    assert over_tail <= 8 < 12 <= over_max   # a bound at 90 %: ~10–20 % of calibrations; ~37 % for the maximum


def test_yaw_search_is_checked():
    with pytest.raises(UserError, match="yaw_search"):
        methods.get("i20_ratio_global", yaw_search="sideways")
    survey = make_survey(columns=3, stops=5, seed=3)
    method = methods.get("log_global", yaw_search="phase", **FAST)
    gmap = methods.get("i20_ratio", mosaic="global").build_map(survey.session)
    with pytest.raises(UserError, match="orientation-tensor"):
        method.match(gmap, np.zeros(SHAPE, np.float32) + survey.crop(200, 200, *SHAPE).astype(np.float32))


@pytest.fixture
def workers_allowed(monkeypatch):
    """As in the groundmap commands: a map build may start worker processes."""
    from groundmap import _parallel

    monkeypatch.setattr(_parallel, "_workers_allowed", True)


def test_calibrating_in_worker_processes_gives_the_in_process_thresholds(calibrated, workers_allowed):
    from groundmap._parallel import core_budget

    if core_budget() < 2:
        pytest.skip("one usable core: calibration runs in process")
    _, method, gmap = calibrated
    shapes = [SHAPE, (80, 100)]
    assert method.calibrate_all(gmap, shapes) == [method.calibrate(gmap, s) for s in shapes]


@pytest.mark.parametrize("inside_bench_worker", [True, False])
def test_no_worker_processes_inside_a_bench_worker_or_unless_allowed(calibrated, monkeypatch, inside_bench_worker):
    """A bench worker (FFT threads capped to its share) and a library caller that did not allow it
    calibrate in process."""
    from groundmap import _parallel
    from groundmap._parallel import fft_threads, set_fft_threads
    from groundmap.methods.plugins import _schwartz_threshold as schwartz

    _, method, gmap = calibrated
    monkeypatch.setattr(schwartz, "process_pool", None)   # would fail if used
    monkeypatch.setattr(_parallel, "_workers_allowed", inside_bench_worker)
    previous = fft_threads()
    set_fft_threads(1 if inside_bench_worker else -1)
    try:
        shapes = [SHAPE, (80, 100)]
        assert method.calibrate_all(gmap, shapes) == [method.calibrate(gmap, s) for s in shapes]
    finally:
        set_fft_threads(previous)


def test_whole_frames_need_as_many_kept_frames_as_the_rate_needs_samples(calibrated):
    """A whole frame has one null crop per kept survey frame: too few frames is a clear error, not a
    threshold from repeated samples."""
    _, method, gmap = calibrated
    kept = len(gmap.extras["null_frames"])
    assert method.null_count(gmap, gmap.frame_size) == min(FAST["null_queries"], kept)
    strict = methods.get("i20_ratio_global", **{**FAST, "false_location_rate": 0.01, "null_queries": 100})
    assert kept < 100
    with pytest.raises(UserError, match="null_frame_step"):
        strict.null_count(gmap, gmap.frame_size)
