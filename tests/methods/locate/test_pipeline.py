"""A method is a composition of parts: every searcher and rule follows its protocol, and a new method
composed of a searcher and a rule takes a few lines and locates a planted place."""

from __future__ import annotations

import inspect

import cv2
import numpy as np
import pytest

from groundmap.methods import MosaicMethod
from groundmap.methods.core import InlierSearcher, MapSearcher, Searcher, SurfaceSearcher
from groundmap.methods.core._features import i20_ratio
from groundmap.methods.core._tiled_search import TiledSearcher
from groundmap.methods.locate import LocatePipeline, Query, Rule
from groundmap.methods.locate._rules import INLIERS, PEAK, SURFACE, BestPeakRule, InlierRule, NullRule, ThresholdRule
from groundmap.methods.plugins._orb import OrbConfig, OrbFit
from groundmap.methods.plugins._phase_corr import PhaseSearcher
from support.surveys import make_survey, make_texture


def _follows(obj, protocol) -> None:
    """``obj`` is a ``protocol`` and each of its methods takes every parameter the protocol's does,
    of the same kind and default."""
    assert isinstance(obj, protocol), (type(obj).__name__, protocol.__name__)
    for name, member in vars(protocol).items():
        if name.startswith("_") or not inspect.isfunction(member):
            continue
        wanted = inspect.signature(member).parameters
        given = inspect.signature(getattr(type(obj), name)).parameters
        for parameter in wanted.values():
            assert parameter.name in given, (type(obj).__name__, name, parameter.name)
            assert given[parameter.name].kind == parameter.kind, (type(obj).__name__, name, parameter.name)
            assert given[parameter.name].default == parameter.default, (type(obj).__name__, name, parameter.name)


def test_every_searcher_and_rule_follows_its_protocol():
    features = i20_ratio(make_texture((200, 240), seed=1).astype(np.float32))
    for searcher in (MapSearcher(features), TiledSearcher(features), PhaseSearcher(features.real, levels=1)):
        _follows(searcher, Searcher)
    for searcher in (MapSearcher(features), TiledSearcher(features)):
        _follows(searcher, SurfaceSearcher)
    _follows(OrbFit(None, OrbConfig(), (60, 80)), InlierSearcher)
    rules = {NullRule(0.01): SURFACE, ThresholdRule(0.5): PEAK, BestPeakRule(): PEAK, InlierRule(8, 0.2): INLIERS}
    for rule, needs in rules.items():
        _follows(rule, Rule)
        assert rule.needs == needs and list(inspect.signature(rule.decide).parameters) == ["evidence"]
    assert not isinstance(PhaseSearcher(features.real, levels=1), SurfaceSearcher)


class Gradient(MosaicMethod):   # a new method: its features, and a locate composed of a searcher and a rule
    name, description = "test_gradient", "gradient-magnitude map; located by the turned-query null"

    def features(self, gray):
        g = cv2.GaussianBlur(gray, (0, 0), 1.5)
        return cv2.magnitude(cv2.Sobel(g, cv2.CV_32F, 1, 0), cv2.Sobel(g, cv2.CV_32F, 0, 1))

    def locate(self, gmap, image, *, near=None, radius_px=None, candidates=1):
        gray, window = self.query_and_window(gmap, image, near, radius_px)
        query = Query(gray, window, gmap.shape, self.features, tracked=near is not None)
        return LocatePipeline(MapSearcher(gmap.features), NullRule(0.01)).locate(query)


def test_a_new_method_in_a_few_lines_builds_and_locates_a_planted_place():
    lines = inspect.getsource(Gradient).strip().splitlines()
    assert len(lines) <= 15
    survey = make_survey(columns=3, stops=4, seed=3)
    method = Gradient()
    gmap = method.build_map(survey.session)
    offset = np.nanmedian(gmap.placements[:, :2] - survey.true_centres(), axis=0)
    x, y = 150, 110
    est = method.locate(gmap, survey.crop(x, y, 100, 140))
    assert est.located, est.reason
    assert est.x_px == pytest.approx(x + 69.5 + offset[0], abs=2.0)
    assert est.y_px == pytest.approx(y + 49.5 + offset[1], abs=2.0)
    elsewhere = make_texture((100, 140), seed=99)   # a floor the map does not hold
    assert not method.locate(gmap, elsewhere).located
