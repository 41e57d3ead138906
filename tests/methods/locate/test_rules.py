"""The located rule: its chance holds on planted chance surfaces, and each verdict comes out where it
is known to be right (a crop of the map, unrelated texture, planted copies, a small map, a window
that misses, turned queries)."""

from __future__ import annotations

import numpy as np
import pytest

from groundmap.methods.core._evidence import Evidence, full_null_peaks, null_view
from groundmap.methods.core._features import i20_ratio
from groundmap.methods.core._levels import Level, Query
from groundmap.methods.core._peaks import distinct_rivals
from groundmap.methods.core._search import MapSearcher
from groundmap.methods.locate._rules import BestPeakRule, NullRule, ThresholdRule, chance_tail
from support.surveys import make_texture


def _scores(z):
    return np.sqrt(-np.expm1(-np.asarray(z)))


def test_chance_maxima_pass_at_the_promised_rate():
    """The best of a chance surface against the null peaks of another of the same size and texture
    (exponential z of a random scale): it passes at rate α in at most about α of 4000 draws."""
    rng = np.random.default_rng(0)
    draws, hits = 4000, {0.05: 0, 0.01: 0}
    for _ in range(draws):
        scale = rng.uniform(0.01, 0.5)
        best = _scores(rng.exponential(scale, 3000).max())
        null = _scores(np.sort(rng.exponential(scale, 3000))[::-1][:64])
        chance = chance_tail(null).chance(float(best))
        for rate in hits:
            hits[rate] += chance < rate
    assert 0.025 * draws < hits[0.05] < 0.055 * draws
    assert 0.004 * draws < hits[0.01] < 0.013 * draws


def test_the_null_view_is_the_query_turned_by_180_degrees():
    """For orientation features turning the picture by 180° turns the feature image and keeps each value."""
    picture = make_texture((60, 80), seed=1).astype(np.float32)
    turned = null_view(i20_ratio(picture))
    inner = (slice(8, -8), slice(8, -8))   # away from the border, where the filters see the same pixels
    assert np.allclose(turned[inner], i20_ratio(picture[::-1, ::-1].copy())[inner], atol=1e-4)


@pytest.fixture(scope="module")
def texture():
    return make_texture((600, 700), seed=5).astype(np.float32)


def test_a_crop_of_the_map_is_located_and_unrelated_texture_is_not(texture):
    searcher, rule = MapSearcher(i20_ratio(texture), levels=2), NullRule(0.01)
    peak, evidence = searcher.locate_with_evidence(i20_ratio(texture[200:320, 300:460]))
    decision = rule.decide(evidence)
    assert (peak.iy, peak.ix) == (200, 300) and decision.verdict == "located" and decision.chance < 1e-4
    other = make_texture((300, 300), seed=6).astype(np.float32)
    for y, x in ((0, 0), (150, 100), (60, 130), (170, 10)):
        _, evidence = searcher.locate_with_evidence(i20_ratio(other[y:y + 120, x:x + 160]))
        decision = rule.decide(evidence)
        assert decision.verdict == "not_found" and decision.chance > 0.01


def test_planted_copies_are_ambiguous_with_both_places(texture):
    floor = texture.copy()
    floor[380:520, 60:240] = floor[40:180, 420:600]          # the patch at (420, 40) is also at (60, 380)
    searcher, rule = MapSearcher(i20_ratio(floor), levels=2), NullRule(0.01)
    query = floor[50:170, 430:590]                           # inside the copied patch: centre (509.5, 109.5)
    peak, evidence = searcher.locate_with_evidence(i20_ratio(query))
    decision = rule.decide(evidence)
    assert decision.verdict == "ambiguous" and len(decision.copies) == 1
    places = [(peak.x + 79.5, peak.y + 59.5), decision.copies[0][:2]]
    truth = {(509.5, 109.5), (149.5, 449.5)}
    for want in truth:   # both places, each within a coarse pixel's reach (the copies' place is on the coarse level)
        assert min(np.hypot(want[0] - x, want[1] - y) for x, y in places) < 6
    # a query outside the copied patch stands out alone
    _, evidence = searcher.locate_with_evidence(i20_ratio(floor[250:370, 300:460]))
    assert rule.decide(evidence).verdict == "located"


def test_a_small_map_locates_a_large_query(texture):
    """A 300 × 360 map has room for only a few rivals of a 200 × 300 query; the null has many peaks."""
    small = texture[100:400, 200:560]
    searcher, rule = MapSearcher(i20_ratio(small), levels=2), NullRule(0.01)
    peak, evidence = searcher.locate_with_evidence(i20_ratio(small[40:240, 30:330]))
    assert len(evidence.rivals) < 4 and len(evidence.null) >= 16
    assert (peak.ix, peak.iy) == (30, 40) and rule.decide(evidence).verdict == "located"


def test_a_window_that_misses_the_place_is_window_edge(texture):
    searcher, rule = MapSearcher(i20_ratio(texture)), NullRule(0.01)
    template = i20_ratio(texture[200:320, 300:460])
    _, inside = searcher.locate_with_evidence(template, window=(280, 180, 330, 230))
    assert rule.decide(inside).verdict == "located"
    _, missed = searcher.locate_with_evidence(template, window=(304, 180, 364, 240))   # true x 300 < 304
    assert missed.at_edge and rule.decide(missed).verdict == "window_edge"
    _, far = searcher.locate_with_evidence(template, window=(430, 150, 490, 210))      # nowhere near
    assert rule.decide(far).verdict in ("window_edge", "not_found")


def test_the_other_rules_are_explicit():
    evidence = Evidence(0.8, (10.0, 20.0))
    assert ThresholdRule(0.7).decide(evidence).located and not ThresholdRule(0.9).decide(evidence).located
    assert BestPeakRule().decide(evidence).located
    edge = Evidence(0.8, (10.0, 20.0), at_edge=True)
    assert {r.decide(edge).verdict for r in (ThresholdRule(0.1), BestPeakRule(), NullRule(0.5))} == {"window_edge"}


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
    from support.surveys import make_survey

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
    from groundmap.methods.locate._yaw import warp_view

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


def test_a_coarse_search_is_decided_on_full_resolution_scores(texture):
    """The best is the search's refined score, and the rivals come best first at full resolution."""
    searcher = MapSearcher(i20_ratio(texture), levels=2)
    peak, evidence = searcher.locate_with_evidence(i20_ratio(texture[200:320, 300:460]))
    assert evidence.best == pytest.approx(peak.score) and peak.score > 0.95
    assert np.all(np.diff(evidence.rivals) <= 0) and np.all(np.diff(evidence.null) <= 0)


def test_full_resolution_null_peaks_that_climb_to_one_maximum_count_once(texture):
    """Two coarse peaks one coarse pixel apart around a planted exact match climb to it: counted once."""
    features = i20_ratio(texture)
    full, query = Level(features, eager=True), Query(features[42:162, 42:202])
    rows, cols = full.valid(query.shape)
    scores = full_null_peaks(full, query, np.array([[10, 10], [10, 11], [60, 80]]), 4, (0, rows), (0, cols))
    assert len(scores) == 2 and scores[0] == pytest.approx(1.0, abs=1e-4) and scores[1] < 0.9


def _chance_peaks(rng, scale, count=16):
    return _scores(np.sort(rng.exponential(scale, 3000))[::-1][:count])


def test_a_turned_retry_beside_a_standing_upright_best_is_ambiguous_with_both():
    """Planted: the upright search's best (0.9906, the true place) does not pass its own null; the
    ±3° retry finds a turned copy elsewhere (0.9956) and reads the true place at the wrong heading
    (0.98, 4.5× more unexplained: a partial copy alone). Beside the upright best it is ambiguous with
    both; a retry whose upright best is chance, or the same place, keeps its verdict."""
    rng = np.random.default_rng(3)
    rule = NullRule(0.01 / 3)
    upright = Evidence(0.9906, (100.0, 100.0), null=_scores(np.sort(rng.exponential(0.6, 3000))[::-1][:24]))
    assert rule.decide(upright).verdict == "not_found"
    chance_rivals = _chance_peaks(rng, 0.1, 15)
    retry = Evidence(0.9956, (900.0, 100.0), rivals=np.r_[0.98, chance_rivals],
                     rival_places=np.r_[[[101.0, 99.0]], rng.uniform(0, 800, (15, 2))],
                     null=_chance_peaks(rng, 0.1, 24))
    decision = rule.decide(retry)
    assert decision.verdict == "located"   # alone, the true place at the wrong heading is a partial copy
    beside = rule.beside_earlier(decision, retry, upright, apart=True)
    assert beside.verdict == "ambiguous" and len(beside.copies) == 1
    assert beside.copies[0][:3] == (100.0, 100.0, 0.9906) and beside.copies[0][3] < rule.rate
    # an upright best that is chance on the retry's surface, or the retry's own place, changes nothing
    assert rule.beside_earlier(decision, retry, Evidence(0.7, (100.0, 100.0)), apart=True) == decision
    assert rule.beside_earlier(decision, retry, upright, apart=False) == decision
