"""One searcher interface: the whole-map and tiled searchers answer alike, and every registered method
and preset locates on a map read in tiles."""

from __future__ import annotations

import numpy as np
import pytest

from groundmap import methods
from groundmap.methods._map import GroundMap
from groundmap.methods.core._features import i20_ratio
from groundmap.methods.core._protocol import Searcher
from groundmap.methods.core._search import MapSearcher
from groundmap.methods.core._tiled_search import TiledSearcher
from groundmap.methods.locate._rules import NullRule
from support.surveys import make_survey, make_texture


def test_both_searchers_are_searchers_and_give_the_same_window_evidence():
    texture = make_texture((500, 600), seed=2).astype(np.float32)
    features = i20_ratio(texture)
    whole, tiled = MapSearcher(features), TiledSearcher(features)
    assert isinstance(whole, Searcher) and isinstance(tiled, Searcher)
    template = features[150:270, 200:360]
    window = (170, 120, 240, 190)
    (a, ea), (b, eb) = whole.locate_with_evidence(template, window=window), tiled.locate_with_evidence(template, window=window)
    assert (a.ix, a.iy) == (b.ix, b.iy) == (200, 150)
    assert ea.best == pytest.approx(eb.best, abs=1e-4) and ea.place == pytest.approx(eb.place)
    assert NullRule(0.01).decide(ea).verdict == NullRule(0.01).decide(eb).verdict == "located"


@pytest.fixture(scope="module")
def survey():
    return make_survey(columns=3, stops=5, seed=7)


@pytest.mark.parametrize("name", methods.names())
def test_every_method_locates_on_a_tiled_map(name, survey, tmp_path_factory):
    method = methods.get(name)
    gmap = method.build_map(survey.session)
    path = tmp_path_factory.mktemp(name) / "m.gmap"
    gmap.save(path)
    tiled = GroundMap.load(path, lazy_bytes=0)
    assert tiled.is_tiled()
    offset = np.nanmedian(gmap.placements[:, :2] - survey.true_centres(), axis=0)
    x, y = 260, 170
    est = method.locate(tiled, survey.crop(x, y, 120, 160))
    truth = (x + 79.5 + offset[0], y + 59.5 + offset[1])
    assert est.located, (name, est.verdict, est.reason)
    assert np.hypot(est.x_px - truth[0], est.y_px - truth[1]) < 3.0, name
