"""The distinct-peak located test: its chance probability holds on planted chance peaks, a true match
stands out, and rivals never share floor with the best peak."""

from __future__ import annotations

import numpy as np

from groundmap.methods.core.peaks import distinct_rivals
from groundmap.methods.core.search import MapSearcher
from groundmap.methods.locate.distinct import RIVALS, stand_out_probability
from test_mosaic_survey import make_texture


def test_chance_peaks_pass_at_the_promised_rate():
    """Top order statistics of exponential z = −log(1 − s²) of any scale: the best passes at rate α
    in about α of the draws (binomial bounds over 4000 draws)."""
    rng = np.random.default_rng(0)
    draws, hits = 4000, {0.05: 0, 0.01: 0}
    for _ in range(draws):
        z = np.sort(rng.exponential(rng.uniform(0.01, 0.5), 3000))[::-1][:RIVALS + 1]
        scores = np.sqrt(-np.expm1(-z))
        p = stand_out_probability(scores[0], scores[1:])
        for rate in hits:
            hits[rate] += p < rate
    assert 0.04 * draws < hits[0.05] < 0.06 * draws
    assert 0.005 * draws < hits[0.01] < 0.015 * draws


def test_a_true_match_stands_out_and_unrelated_texture_does_not():
    texture = make_texture((600, 700), seed=5).astype(np.float32)
    other = make_texture((300, 300), seed=6).astype(np.float32)
    searcher = MapSearcher(texture, levels=2)
    peak, best, rivals, room = searcher.locate_with_rivals(texture[200:320, 300:460], rivals=RIVALS)
    assert (peak.iy, peak.ix) == (200, 300) and len(rivals) == RIVALS
    assert stand_out_probability(best, rivals, room=room) < 1e-4

    def chance(crop):
        _, best, rivals, room = searcher.locate_with_rivals(crop, rivals=RIVALS)
        return stand_out_probability(best, rivals, room=room)

    chances = [chance(other[y:y + 120, x:x + 160]) for y, x in ((0, 0), (150, 100), (60, 130), (170, 10))]
    assert min(chances) > 0.01


def test_rivals_share_no_floor_with_the_best_and_come_best_first():
    surface = np.zeros((100, 120), np.float32)
    surface[50, 60] = 0.9             # the best
    surface[55, 70] = 0.8             # overlaps the best's 20 × 30 window: not a rival
    surface[5, 5], surface[90, 110], surface[5, 100] = 0.5, 0.7, 0.6
    surface[6, 7] = 0.55              # half a window from (5, 5) or nearer: the same rival
    rivals = distinct_rivals(surface, (50, 60), (20, 30), count=8)
    assert np.allclose(rivals, [0.7, 0.6, 0.55])
