"""groundmap: robot self-positioning from floor texture.

The public API in one place: read and write survey sessions, pick a method,
build or load a ground map and locate a picture in it.

>>> import groundmap
>>> survey = groundmap.read_session("survey.mcap")        # doctest: +SKIP
>>> method = groundmap.get_method("i20_ratio_global")      # doctest: +SKIP
>>> gmap = method.build_map(survey)                        # doctest: +SKIP
>>> est = groundmap.locate(gmap, image)                    # doctest: +SKIP

The stages live in three subpackages: :mod:`groundmap.datasets` (sessions,
MCAP, recorders, synthetic floors), :mod:`groundmap.methods` (features,
mosaicing, locating, the method plugins) and :mod:`groundmap.bench` (the
benchmark harness and the ``groundmap`` command).
"""

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

# Absolute, unlike the package's other imports: pytest imports the repository root's __init__.py
# on its own, under the checkout folder's name (which may be no identifier, as in "groundmap-main"),
# and these then still find the installed package.
from groundmap.datasets import Frame, Pose, Session, UserError, read_session, write_session
from groundmap.methods import DEFAULT_METHOD, Estimate, GroundMap, Method, available, register
from groundmap.methods import get as get_method

try:
    __version__ = _version("groundmap")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"


def load_map(path) -> GroundMap:
    """Read a ground map file written by ``groundmap map build`` or :meth:`GroundMap.save`."""
    return GroundMap.load(path)


def locate(gmap: GroundMap, image, *, near=None, radius_px=None, candidates: int = 1) -> Estimate:
    """Where ``image`` lies in ``gmap``, with the method and config the map was built with.

    Parameters
    ----------
    gmap : GroundMap
        A loaded or freshly built map.
    image : ndarray
        uint8 gray (H×W) or BGR (H×W×3) picture of the floor.
    near, radius_px : optional
        A map-pixel prior ``(x_px, y_px)`` and the radius of the window searched around it.
    candidates : int, optional
        How many distinct places to list in ``Estimate.candidates`` (as ``groundmap locate --candidates``).

    Returns
    -------
    Estimate
        Map-pixel position, yaw, score, confidence and whether it is located.
    """
    method = get_method(gmap.method, **gmap.config)
    return method.locate(gmap, image, near=near, radius_px=radius_px, candidates=candidates)


__all__ = ["DEFAULT_METHOD", "Estimate", "Frame", "GroundMap", "Method", "Pose", "Session", "UserError",
           "available", "get_method", "load_map", "locate", "read_session", "register", "write_session",
           "__version__"]
