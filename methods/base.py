"""The method contract: build a map once from a survey, then locate many images in it.

A method subclasses :class:`Method`, names itself, describes itself in one
line and declares a dataclass ``Config``. The base class merges the caller's
overrides into the config defaults and rejects unknown keys (a typo must fail
loudly), as hloc's ``default_conf`` does but typed.
"""

from __future__ import annotations

import abc
import dataclasses
import json
from typing import ClassVar

import numpy as np

from groundmap.datasets.errors import UserError
from groundmap.datasets.session import Session

from .estimate import Estimate
from .map import GroundMap


@dataclasses.dataclass(frozen=True)
class NoConfig:
    """Config of a method without options."""


class Method(abc.ABC):
    """Base class of every localization method.

    Subclasses set ``name``, ``description`` and ``Config`` and implement
    :meth:`build_map` and :meth:`locate`.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    Config: ClassVar[type] = NoConfig

    def __init__(self, config=None, **overrides):
        base = config if config is not None else self.Config()
        if isinstance(base, dict):
            overrides = {**base, **overrides}
            base = self.Config()
        known = {f.name for f in dataclasses.fields(self.Config)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise UserError(f"method {self.name!r}: unknown config key(s) {unknown}; "
                            f"known: {sorted(known) or 'none'}")
        try:
            self.config = dataclasses.replace(base, **overrides)
        except (TypeError, ValueError) as exc:
            raise UserError(f"method {self.name!r}: bad config ({exc})") from exc

    def config_dict(self) -> dict:
        """The config as plain JSON values (tuples become lists), as stored in and read from a map."""
        return json.loads(json.dumps(dataclasses.asdict(self.config)))

    @abc.abstractmethod
    def build_map(self, survey: Session) -> GroundMap:
        """Mosaic the survey into a ground map in this method's features."""

    @abc.abstractmethod
    def locate(self, gmap: GroundMap, image: np.ndarray, *, near: tuple[float, float] | None = None,
               radius_px: float | None = None, candidates: int = 1) -> Estimate:
        """Where the centre of ``image`` lies in ``gmap``.

        Parameters
        ----------
        gmap : GroundMap
            A map built by this method.
        image : ndarray
            uint8 gray (H×W) or BGR (H×W×3) picture of the floor.
        near : (float, float), optional
            Map-pixel prior ``(x_px, y_px)`` of the image centre; with
            ``radius_px`` the search is restricted to that window (tracking).
        radius_px : float, optional
            Radius of the search window around ``near``.
        candidates : int
            With k > 1, ``Estimate.candidates`` lists up to k best distinct
            places, best first (a method that can only give its answer lists
            that alone).
        """

    def check_map(self, gmap: GroundMap) -> None:
        """Refuse a map built by another method."""
        if gmap.method != self.name:
            raise UserError(f"map was built by method {gmap.method!r}, not {self.name!r}; locate in it with "
                            f"methods.get({gmap.method!r}, **gmap.config) (groundmap.locate does), or build "
                            f"a {self.name} map")
