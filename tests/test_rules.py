"""The located rule on the map's chance model: each verdict comes out where it is known to be right (a
crop of the map, unrelated texture, planted copies, a partial copy, a small map, a window that misses,
turned queries), unrelated texture is located at most at about the promised rate, and one model
answers a map and a window."""

from __future__ import annotations

import numpy as np
import pytest

from groundmap.methods.core.evidence import Evidence, power_grid
from groundmap.methods.core.features import i20_ratio
from groundmap.methods.core.peaks import distinct_rivals
from groundmap.methods.core.scores import schwartz_scores
from groundmap.methods.core.search import MapSearcher
from groundmap.methods.locate.chance_learn import learn_model
from groundmap.methods.locate.chance_model import ChanceModel
from groundmap.methods.locate.rules import BestPeakRule, ChanceRule, ThresholdRule
from conftest import smooth_noise
from test_mosaic_survey import make_texture


def survey_of(floor: np.ndarray, seed: int = 0):
    """Overlapping 240 × 320 views of ``floor`` with a little camera noise, and their centres (yaw 0)."""
    rng = np.random.default_rng(seed)
    frames, centres = [], []
    for y0 in range(0, floor.shape[0] - 239, 150):
        for x0 in range(0, floor.shape[1] - 319, 180):
            view = floor[y0:y0 + 240, x0:x0 + 320].astype(np.float32)
            frames.append(view + rng.normal(0.0, 3.0, view.shape).astype(np.float32))
            centres.append((x0 + 159.5, y0 + 119.5, 0.0))
    return frames, np.array(centres)


def model_of(floor: np.ndarray) -> ChanceModel:
    frames, centres = survey_of(floor)
    return learn_model(i20_ratio(floor), frames, centres, i20_ratio, patches=24)


@pytest.fixture(scope="module")
def texture():
    return make_texture((600, 700), seed=5).astype(np.float32)


@pytest.fixture(scope="module")
def model(texture):
    return model_of(texture)


def test_a_crop_of_the_map_is_located_and_unrelated_texture_is_not(texture, model):
    searcher, rule = MapSearcher(i20_ratio(texture), levels=2), ChanceRule(model, 0.01)
    noisy = texture + np.random.default_rng(1).normal(0, 3, texture.shape).astype(np.float32)
    peak, evidence = searcher.locate_with_evidence(i20_ratio(noisy[200:320, 300:460]), margin=rule.margin((120, 160)))
    decision = rule.decide(evidence)
    assert (peak.iy, peak.ix) == (200, 300) and decision.verdict == "located" and decision.chance < 1e-4
    other = make_texture((700, 700), seed=6).astype(np.float32)
    located = 0
    for k in range(40):
        y, x = 20 + 140 * (k // 5) % 560, 20 + 100 * (k % 5)
        _, evidence = searcher.locate_with_evidence(i20_ratio(other[y:y + 120, x:x + 160]))
        located += rule.decide(evidence).verdict != "not_found"
    assert located <= 1   # at 1 %: none, or one by bad luck, of 40 unrelated views


def test_planted_copies_are_ambiguous_and_a_partial_copy_is_not(texture):
    floor = texture.copy()
    floor[380:520, 60:240] = floor[40:180, 420:600]          # the patch at (420, 40) is also at (60, 380)
    rule = ChanceRule(model_of(floor), 0.01)
    searcher = MapSearcher(i20_ratio(floor), levels=2)
    query = floor[50:170, 430:590] + np.random.default_rng(2).normal(0, 3, (120, 160)).astype(np.float32)
    peak, evidence = searcher.locate_with_evidence(i20_ratio(query), margin=rule.margin(query.shape))
    decision = rule.decide(evidence)
    assert decision.verdict == "ambiguous" and len(decision.copies) == 1
    places = [(peak.x + 79.5, peak.y + 59.5), decision.copies[0][:2]]
    for want in ((509.5, 109.5), (149.5, 449.5)):   # both places
        assert min(np.hypot(want[0] - x, want[1] - y) for x, y in places) < 2
    # a copy blended half with other texture (a clone stamped at half opacity) explains the query less well
    partial = texture.copy()
    other = make_texture((140, 180), seed=9).astype(np.float32)
    partial[380:520, 60:240] = 0.5 * texture[40:180, 420:600] + 0.5 * other
    rule = ChanceRule(model_of(partial), 0.01)
    searcher = MapSearcher(i20_ratio(partial), levels=2)
    query = partial[50:170, 430:590] + np.random.default_rng(2).normal(0, 3, (120, 160)).astype(np.float32)
    peak, evidence = searcher.locate_with_evidence(i20_ratio(query), margin=rule.margin(query.shape))
    assert (peak.ix, peak.iy) == (430, 50) and rule.decide(evidence).verdict == "located"


def test_a_small_map_locates_a_large_query(texture):
    """A 300 × 360 map has room for only a few rivals of a 200 × 300 query; its model needs none."""
    small = texture[100:400, 200:560]
    rule = ChanceRule(model_of(small), 0.01)
    searcher = MapSearcher(i20_ratio(small), levels=2)
    peak, evidence = searcher.locate_with_evidence(i20_ratio(small[40:240, 30:330] + 2.0))
    assert (peak.ix, peak.iy) == (30, 40) and rule.decide(evidence).verdict == "located"


def test_a_window_that_misses_the_place_is_window_edge(texture, model):
    searcher, rule = MapSearcher(i20_ratio(texture)), ChanceRule(model, 0.01)
    template = i20_ratio(texture[200:320, 300:460])
    _, inside = searcher.locate_with_evidence(template, window=(280, 180, 330, 230))
    assert inside.placements == 51 * 51 and rule.decide(inside).verdict == "located"
    _, missed = searcher.locate_with_evidence(template, window=(304, 180, 364, 240))   # true x 300 < 304
    assert missed.at_edge and rule.decide(missed).verdict == "window_edge"
    _, far = searcher.locate_with_evidence(template, window=(430, 150, 490, 210))      # nowhere near
    assert rule.decide(far).verdict in ("window_edge", "not_found")


def test_one_model_answers_windows_and_maps_by_their_placements(model):
    """Chance grows with the placements a search covers and falls with the score; a query's chance
    scale is larger for a smoother template (fewer independent samples), and follows the chance scores
    a noisy view really has against unrelated floor (noise lowers them less than its own spectrum says)."""
    view = i20_ratio(make_texture((120, 160), seed=3).astype(np.float32))
    power = power_grid(view)
    small, large = (model.chance((120, 160), 0.5, power, n) for n in (33 * 33, 2000 * 2000))
    assert 0.0 < small < large <= 1.0
    assert model.chance((120, 160), 0.9, power, 2000 * 2000) < model.chance((120, 160), 0.6, power, 2000 * 2000)
    fine, smooth = (smooth_noise((120, 160), 1, sigma=s, complex_=True) for s in (1.0, 6.0))
    assert model.scale(power_grid(smooth), smooth.shape) > 3 * model.scale(power_grid(fine), fine.shape)
    white = (np.random.default_rng(0).standard_normal((120, 160)) * np.abs(view).std()).astype(np.complex64)
    unrelated = i20_ratio(make_texture((400, 400), seed=8).astype(np.float32))
    measured = [float(np.mean(schwartz_scores(unrelated, t) ** 2)) for t in (view, view + white)]
    predicted = [model.scale(power_grid(t), t.shape) for t in (view, view + white)]
    assert 0.7 < (predicted[1] / predicted[0]) / (measured[1] / measured[0]) < 1.4


def test_the_model_is_stored_with_the_map_and_says_what_it_holds(model):
    again = ChanceModel.from_extras(model.to_extras())
    assert np.array_equal(again.tails, model.tails, equal_nan=True) and np.array_equal(again.true_z_all, model.true_z_all, equal_nan=True)
    assert ChanceModel.from_extras({}) is None
    lines = model.describe()
    assert len(lines) == len(model.sizes) and "map patches" in lines[1] and "copy margin" in lines[1]
    assert model.copy_margin((120, 160)) > 0.0


def test_the_other_rules_are_explicit(model):
    evidence = Evidence(0.8, (10.0, 20.0))
    assert ThresholdRule(0.7).decide(evidence).located and not ThresholdRule(0.9).decide(evidence).located
    assert BestPeakRule().decide(evidence).located
    edge = Evidence(0.8, (10.0, 20.0), at_edge=True)
    assert {r.decide(edge).verdict for r in (ThresholdRule(0.1), BestPeakRule(), ChanceRule(model, 0.5))} \
        == {"window_edge"}


def test_rivals_share_no_floor_with_the_best_and_come_best_first():
    surface = np.zeros((100, 120), np.float32)
    surface[50, 60] = 0.9             # the best
    surface[55, 70] = 0.8             # overlaps the best's 20 × 30 window: not a rival
    surface[5, 5], surface[90, 110], surface[5, 100] = 0.5, 0.7, 0.6
    surface[6, 7] = 0.55              # half a window from (5, 5) or nearer: the same rival
    rivals, places = distinct_rivals(surface, (50, 60), (20, 30), count=8, places=True)
    assert np.allclose(rivals, [0.7, 0.6, 0.55]) and places.tolist() == [[90, 110], [5, 100], [6, 7]]


@pytest.fixture(scope="module")
def default_map():
    from groundmap import methods
    from test_mosaic_survey import make_survey

    survey = make_survey(columns=3, stops=5, seed=11)
    method = methods.get("i20_ratio_global")
    gmap = method.build_map(survey.session)
    offset = np.nanmedian(gmap.placements[:, :2] - survey.true_centres(), axis=0)
    return survey, method, gmap, offset


def test_a_wrong_near_is_never_located(default_map):
    """``near`` far from the truth (the window holds only other floor) or just missing it (the best
    lies on the window's edge) is not located; a window around the truth is, at the truth."""
    survey, method, gmap, offset = default_map
    x, y = 240, 160
    query = survey.crop(x, y, 120, 160)
    truth = np.array([x + 79.5, y + 59.5]) + offset
    est = method.locate(gmap, query, near=tuple(truth + (30.0, -20.0)), radius_px=60)
    assert est.located and np.hypot(*(np.array([est.x_px, est.y_px]) - truth)) < 1.0
    far = method.locate(gmap, query, near=tuple(truth + (250.0, 150.0)), radius_px=60)
    assert far.verdict in ("not_found", "window_edge") and not far.located
    edge = method.locate(gmap, query, near=tuple(truth + (66.0, 0.0)), radius_px=60)
    assert edge.verdict == "window_edge" and edge.reason
    assert edge.x_px == pytest.approx(truth[0] + 6.0, abs=1.5)   # the best place is kept: the window's edge


def test_any_heading_is_decided_by_the_same_rule(default_map):
    from groundmap.methods.locate.yaw import warp_view

    survey, method, gmap, offset = default_map
    x, y = 300, 200
    view = survey.crop(x - 60, y - 60, 240, 280).astype(np.float32)
    for yaw_deg in (90.0, 170.0, -120.0):
        turned = warp_view(view, np.radians(yaw_deg))[60:180, 60:220]
        est = method.locate(gmap, np.clip(turned, 0, 255).astype(np.uint8))
        truth = np.array([x + 79.5, y + 59.5]) + offset
        assert est.located, (yaw_deg, est.reason)
        assert np.hypot(est.x_px - truth[0], est.y_px - truth[1]) < 2.0
        assert abs(np.angle(np.exp(1j * (est.yaw - np.radians(yaw_deg))))) < np.radians(1.0)


def test_a_coarse_search_is_decided_on_full_resolution_scores(texture, model):
    """The best is the search's refined score; rivals near it are read again at full resolution."""
    floor = texture.copy()
    floor[380:520, 60:240] = floor[40:180, 420:600]
    searcher = MapSearcher(i20_ratio(floor), levels=2)
    peak, evidence = searcher.locate_with_evidence(i20_ratio(floor[50:170, 430:590]), margin=lambda level: 5.0)
    assert evidence.best == pytest.approx(peak.score) and peak.score > 0.95
    assert evidence.rivals[0] == pytest.approx(peak.score, abs=1e-3) and np.all(np.diff(evidence.rivals) <= 0)


def test_a_turned_retry_beside_a_standing_upright_best_is_ambiguous_with_both(model):
    """The upright search's best (0.97, the true place) did not pass; the ±3° retry finds a turned
    copy elsewhere (0.975) and no rival near it. Beside the upright best it is ambiguous with both; a
    retry whose upright best is chance, or the same place, keeps its verdict."""
    rule = ChanceRule(model, 0.01 / 3)
    power = power_grid(i20_ratio(make_texture((120, 160), seed=3).astype(np.float32)))
    upright = Evidence(0.97, (100.0, 100.0), placements=400_000, power=power, shape=(120, 160))
    retry = Evidence(0.975, (900.0, 100.0), placements=400_000, power=power, shape=(120, 160))
    decision = rule.decide(retry)
    assert decision.verdict == "located"
    beside = rule.beside_earlier(decision, retry, upright, apart=True)
    assert beside.verdict == "ambiguous" and len(beside.copies) == 1
    assert beside.copies[0][:3] == (100.0, 100.0, 0.97) and beside.copies[0][3] < rule.rate
    assert rule.beside_earlier(decision, retry, Evidence(0.3, (100.0, 100.0)), apart=True) == decision
    assert rule.beside_earlier(decision, retry, upright, apart=False) == decision
