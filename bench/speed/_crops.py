"""One method on one crop size, timed: global locates, tracking locates and the ``cv2`` baseline.

Each kind is timed in its own loop over the same crops, as a program doing
that job runs it, and every answer is judged against the map-relative truth
(and, for the first method, against its exhaustive search).
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from ... import methods
from ..._parallel import one_opencv_thread
from ...datasets._session import Session
from ...methods.core._features import to_gray
from ...methods.tracking._tracker import Tracker
from .._crops import centred_crop, parse_crop

#: The tracking prior is the true place moved by a whole number of px up to this, per axis
#: (a constant-velocity prediction at 30 Hz of a robot that brakes or turns gently).
PRIOR_JITTER_PX = 3
#: Half-size of the tracking window timed per crop: the one the tracker opens for that error.
TRACKING_RADIUS_PX = Tracker.radius_for(PRIOR_JITTER_PX)
#: An answer within this distance (px) of the exhaustive search's agrees with it.
AGREEMENT_PX = 0.5


def sample_indices(count: int, repeat: int) -> np.ndarray:
    """``repeat`` query indices spread evenly over ``count`` queries (all of them when fewer)."""
    return np.unique(np.linspace(0, count - 1, min(repeat, count)).round().astype(int))


def baseline_locate(gray_map: np.ndarray, crop: np.ndarray) -> tuple[float, float]:
    """Map-pixel centre of the best ``cv2.matchTemplate(TM_CCORR_NORMED)`` placement of a gray crop.

    Parameters
    ----------
    gray_map : ndarray of float32
        The map's gray mosaic.
    crop : ndarray
        uint8 gray or BGR crop.
    """
    template = to_gray(crop)
    scores = cv2.matchTemplate(gray_map, template, cv2.TM_CCORR_NORMED)
    _, _, _, (x, y) = cv2.minMaxLoc(scores)
    h, w = template.shape
    return x + (w - 1) / 2.0, y + (h - 1) / 2.0


def timed(call):
    """``call()``'s result and the ms it took."""
    start = time.perf_counter()
    result = call()
    return result, (time.perf_counter() - start) * 1e3


def _each(call, images, priors) -> tuple[list, list[float]]:
    """``call(image, prior)`` for every crop: the answers and the ms each took."""
    answers, times = [], []
    for image, prior in zip(images, priors):
        answer, ms = timed(lambda: call(image, prior))
        answers.append(answer)
        times.append(ms)
    return answers, times


def _place(estimate) -> tuple[float, float]:
    """Map-pixel centre of an estimate, NaN when it claims no place."""
    return (estimate.x_px, estimate.y_px) if estimate.located else (np.nan, np.nan)


def _median(values) -> float:
    return round(float(np.median(values)), 3)


def _share_within(points: list[tuple[float, float]], truth: np.ndarray, tolerance_px: float) -> float:
    errors = np.hypot(*(np.asarray(points, float) - truth).T)
    return round(float(np.mean(errors <= tolerance_px)), 3)


def exhaustive_twin(method):
    """The same method searching every placement at full resolution, or None if it has no coarse search."""
    config = method.config_dict()
    if "coarse_levels" not in config:
        return None
    return methods.get(method.name, **{**config, "coarse_levels": 0})


def measure_crop(method, gmap, queries: Session, truth_px: np.ndarray, indices: np.ndarray, crop: str, *,
                 tolerance_px: float, radius_px: float, rng: np.random.Generator, exhaustive=None) -> dict:
    """Median times and correct shares of one method on one crop size (see the module docstring).

    With ``exhaustive`` (from :func:`exhaustive_twin`), also the share of
    global answers within :data:`AGREEMENT_PX` of its answers (untimed).
    """
    cut = centred_crop(*parse_crop(crop), queries.frames[0].image.shape[:2])
    images = [cut.apply(queries.frames[i].image) for i in indices]
    truth = truth_px[indices]
    priors = truth + rng.integers(-PRIOR_JITTER_PX, PRIOR_JITTER_PX + 1, truth.shape)
    gray_map = gmap.gray.astype(np.float32)
    # Each kind in its own loop over the crops, as a program doing that job runs it: one kind's
    # memory traffic (the baseline's map-sized score surface) does not slow the next. Each at its
    # best: locates with OpenCV single-threaded (small images), the baseline with all its threads.
    with one_opencv_thread():
        _, first_ms = timed(lambda: method.locate(gmap, images[0]))
        method.locate(gmap, images[0], near=tuple(priors[0]), radius_px=radius_px)   # warm the window caches
        found, global_times = _each(lambda image, _: _place(method.locate(gmap, image)), images, priors)
        track_found, track_times = _each(
            lambda image, prior: _place(method.locate(gmap, image, near=tuple(prior), radius_px=radius_px)),
            images, priors)
    baseline_locate(gray_map, images[0])
    base_found, base_times = _each(lambda image, _: baseline_locate(gray_map, image), images, priors)
    global_ms, baseline_ms = _median(global_times), _median(base_times)
    agreement = None
    if exhaustive is not None:
        full = np.array([_place(exhaustive.locate(gmap, image)) for image in images])
        agreement = _share_within(found, full, AGREEMENT_PX)
    return {"method": method.name, "crop": crop, "queries": len(images), "first_global_ms": round(first_ms, 3),
            "global_ms": global_ms, "tracking_ms": _median(track_times), "baseline_ms": baseline_ms,
            "ratio": round(global_ms / baseline_ms, 4) if baseline_ms > 0 else None,
            "global_correct": _share_within(found, truth, tolerance_px),
            "tracking_correct": _share_within(track_found, truth, tolerance_px),
            "baseline_correct": _share_within(base_found, truth, tolerance_px), "exhaustive_agreement": agreement}
