"""The method contract: build a map once from a survey, then locate many images in it.

A method subclasses :class:`Method`, names itself, describes itself in one
line and declares a dataclass ``Config`` (its options in groups by concern,
:mod:`methods._options`, and its own fields). The base class merges the
caller's flat overrides into the config defaults and refuses an option the
method does not read (a typo, or another method's option, must fail loudly),
as hloc's ``default_conf`` does but typed. A map is identified by the
build-time options (:meth:`Method.map_identity`).
"""

from __future__ import annotations

import abc
import dataclasses
from typing import ClassVar

import numpy as np

from ..datasets._session import Session
from ..errors import UserError
from ._config import build_identity, build_values, configured, flat_values
from ._estimate import Estimate
from ._map import GroundMap
from ._registry import get
from ._tiles import Tiling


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
        try:
            self.config = configured(base, overrides, self.name)
        except UserError:   # an unread option, a type or a config's own check: its message names the option
            raise
        except (TypeError, ValueError) as exc:
            raise UserError(f"method {self.name!r}: bad config ({exc})") from exc

    def config_dict(self) -> dict:
        """The options by flat name as plain JSON values (tuples become lists), as stored in and read from a map."""
        return flat_values(self.config)

    def map_identity(self) -> str:
        """Digest of this method's name and build-time config: methods with the same one build the same
        map, so every locate variant (other locate-time fields) can share one."""
        return build_identity(self.name, self.config)

    @classmethod
    def from_map(cls, path) -> tuple["Method", GroundMap]:
        """Load the map file at ``path`` and the method, with the config, that built it.

        Parameters
        ----------
        path : path-like
            A map written by ``groundmap map build`` or :meth:`GroundMap.save`.

        Returns
        -------
        (Method, GroundMap)
            Ready for ``method.locate(gmap, image)``.
        """
        gmap = GroundMap.load(path)
        method = get(gmap.method, **gmap.config)
        if not isinstance(method, cls):
            raise UserError(f"{path}: built by {gmap.method!r}, not a {cls.__name__} method")
        return method, gmap

    @abc.abstractmethod
    def build_map(self, survey: Session, *, tiling: Tiling = Tiling(), scheduler: str | None = None) -> GroundMap:
        """Mosaic the survey into a ground map in this method's features.

        Parameters
        ----------
        survey : Session
            The survey frames.
        tiling : Tiling
            How the map is tiled (its file's tile side; the size above which it
            is built into a file). A method that holds its map whole may ignore it.
        scheduler : str, optional
            Address of a Dask scheduler to spread the build's work over
            (``tcp://HOST:PORT``); a method without such work ignores it.
        """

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

    def phase_window_search(self, gmap: GroundMap) -> bool:
        """Whether a tracker may search a window of ``gmap`` by one correlation of ``searcher(gmap)`` with
        ``features(gray)``, the yaw read from the match's phase (faster than a windowed :meth:`locate`).
        No by default: a method that offers it has both and features whose phase is the orientation."""
        return False

    def any_heading_search(self, gmap: GroundMap) -> bool:
        """Whether :meth:`locate` in ``gmap`` proposes headings from the map's keypoints
        (their cache built once per map), so a tracker builds them before its first frame. No by default."""
        return False

    def check_map(self, gmap: GroundMap) -> None:
        """Refuse a map built by another method, or with other build-time config values."""
        if gmap.method != self.name:
            raise UserError(f"map was built by method {gmap.method!r}, not {self.name!r}; locate in it with "
                            f"methods.get({gmap.method!r}, **gmap.config) (groundmap.locate does), or build "
                            f"a {self.name} map")
        differ = {k: v for k, v in build_values(self.config).items() if k in gmap.config and gmap.config[k] != v}
        if differ:
            key = next(iter(differ))
            raise UserError(f"map was built with {key}={gmap.config[key]!r}, this {self.name} method has "
                            f"{key}={differ[key]!r} (a build-time option); locate with the map's config "
                            "(Method.from_map) or rebuild the map")
