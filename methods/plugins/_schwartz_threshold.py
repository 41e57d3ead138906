"""The calibrated located threshold of the Schwartz methods (``located_rule="threshold"``).

A robust method deciding by threshold keeps survey frames with its map and
sets, per query shape, the score that only ``false_location_rate`` of null
samples (survey-frame crops located away from their true place) pass
(:mod:`methods.locate._calibration`, docs/beyond-the-thesis.md section 4). The
rule object is :class:`methods.locate._rules.ThresholdRule`; no preset uses
it since the null rule needs nothing calibrated.
"""

from __future__ import annotations

import time

import numpy as np

from ..._parallel import core_budget, one_opencv_thread, process_pool, set_fft_threads
from ...datasets._session import Session
from ...errors import UserError
from .._config import locate_identity
from .._map import GroundMap
from .._tiles import Tiling
from ..core._features import to_gray
from ..locate._calibration import Calibration, min_null_samples, null_crop_scores
from ..locate._calibration import calibrate as calibrate_scores
from ._feature_method import MosaicMethod


def shape_label(shape) -> str:
    """``"HxW"``: the key of a located threshold in the map's metadata."""
    return f"{int(shape[0])}x{int(shape[1])}"


class ThresholdCalibration(MosaicMethod):
    """Build-time null frames and thresholds, for a Schwartz method's ``match`` (null samples)."""

    def build_map(self, survey: Session, *, tiling: Tiling = Tiling(), scheduler: str | None = None) -> GroundMap:
        """The mosaic map; a robust method deciding by threshold also keeps null frames and the thresholds."""
        gmap = super().build_map(survey, tiling=tiling, scheduler=scheduler)
        if self.config.robust and self.config.calibration.located_rule == "threshold":
            start = time.perf_counter()
            kept = [k for k in range(0, len(survey), self.config.calibration.null_frame_step)
                    if not np.isnan(gmap.placements[k, 0])]
            gmap.extras["null_frames"] = np.stack([
                np.clip(np.rint(to_gray(survey.frames[k].image)), 0, 255).astype(np.uint8) for k in kept])
            gmap.extras["null_frame_index"] = np.asarray(kept, np.int64)
            # whole frames too (what `groundmap track` locates, which would otherwise stall its first
            # frame), when enough frames are kept for distinct whole-frame null samples
            frame = tuple(gmap.frame_size)
            shapes = dict.fromkeys((*self.config.calibration.calibrate_shapes, frame))
            fits = [s for s in shapes if s[0] <= frame[0] and s[1] <= frame[1]
                    and (s != frame or len(kept) >= min_null_samples(self.config.rule.false_location_rate, tail=True))]
            stamp = {"confidence": self.config.rule.null_confidence, "locate": locate_identity(self.config)}
            gmap.meta["located_thresholds"] = {shape_label(s): {**c.to_dict(), **stamp}
                                               for s, c in zip(fits, self.calibrate_all(gmap, fits))}
            gmap.meta["calibrate_s"] = round(time.perf_counter() - start, 3)
        return gmap

    def calibrate_all(self, gmap: GroundMap, shapes) -> list[Calibration]:
        """:meth:`calibrate` of each shape. When this process may use several cores (not inside a
        bench worker, which has its share of them), the null samples are scored in parts of
        :data:`NULL_PART` over worker processes, the largest shapes' first, so the cores finish together."""
        shapes = [tuple(s) for s in shapes]
        workers = core_budget()
        if workers <= 1:
            with one_opencv_thread():
                return [self.calibrate(gmap, s) for s in shapes]
        counts = {s: self.null_count(gmap, s) for s in sorted(set(shapes), key=lambda s: -s[0] * s[1])}
        parts = [(s, slice(start, min(start + NULL_PART, n))) for s, n in counts.items()
                 for start in range(0, n, NULL_PART)]
        scores: dict[tuple[int, int], list[float]] = {s: [] for s in shapes}
        with process_pool(min(workers, len(parts)), initializer=_calibration_worker, initargs=(self, gmap)) as pool:
            for (shape, _), part_scores in zip(parts, pool.map(_null_scores_in_worker, parts)):
                scores[shape] += part_scores
        return [self._calibration(scores[s]) for s in shapes]

    def calibrate(self, gmap: GroundMap, shape: tuple[int, int]) -> Calibration:
        """Located threshold for queries of ``shape``, from :meth:`null_scores`."""
        return self._calibration(self.null_scores(gmap, shape))

    def null_count(self, gmap: GroundMap, shape: tuple[int, int]) -> int:
        """How many null samples calibrate ``shape``: ``null_queries``, but whole frames (one crop
        each) at most one per kept survey frame."""
        if "null_frames" not in gmap.extras:
            raise UserError(f"map built by {gmap.method!r} keeps no survey frames to calibrate `located` "
                            "with; rebuild it with robust=true")
        if tuple(shape) == tuple(gmap.frame_size):
            kept, fewest = len(gmap.extras["null_frames"]), min_null_samples(self.config.rule.false_location_rate)
            if kept < fewest:
                raise UserError(f"whole-frame queries: the map keeps {kept} survey frames, fewer than the {fewest} "
                                f"distinct null samples a false-location rate of {self.config.rule.false_location_rate} "
                                "needs; rebuild it with a smaller null_frame_step or raise false_location_rate")
            return min(self.config.rule.null_queries, kept)
        return self.config.rule.null_queries

    def null_scores(self, gmap: GroundMap, shape: tuple[int, int], part: slice = slice(None)) -> list[float]:
        """Scores of null crops of the kept survey frames (``part`` of :meth:`null_count`), each
        located by :meth:`match` with its true neighbourhood excluded (never evaluation queries)."""
        count = self.null_count(gmap, shape)
        index = np.asarray(gmap.extras["null_frame_index"], np.int64)

        def score_elsewhere(crop, centre):
            found = self.match(gmap, to_gray(crop), away_from=centre)
            return 0.0 if found is None else found.score

        return null_crop_scores(score_elsewhere, list(gmap.extras["null_frames"]), gmap.placements[index],
                                tuple(shape), count, seed=0, part=part)

    def _calibration(self, scores) -> Calibration:
        return calibrate_scores(scores, self.config.rule.false_location_rate, tail_confidence=self.config.rule.null_confidence)

    def located_threshold(self, gmap: GroundMap, shape: tuple[int, int]) -> float:
        """The threshold for ``shape``: saved with the map, else calibrated once per process.

        Either is keyed on the locate-time config (:func:`methods._config.locate_identity`): the null
        samples are located with it, so another rate, grid or search breadth calibrates anew.
        """
        identity = locate_identity(self.config)
        key = ("located_threshold", tuple(shape), identity)
        if key not in gmap.cache:
            saved = gmap.meta.get("located_thresholds", {}).get(shape_label(shape))
            if saved and saved.get("locate") == identity:
                gmap.cache[key] = float(saved["threshold"])
            else:
                gmap.cache[key] = self.calibrate(gmap, shape).threshold
        return gmap.cache[key]



#: Null samples a calibration worker scores at a time (a tenth of a shape's at the default 200).
NULL_PART = 20
_WORKER: dict = {}   # in a calibration worker process: the method and the map


def _calibration_worker(method: ThresholdCalibration, gmap: GroundMap) -> None:
    """Set up a calibration worker: one thread, the method and map kept for all its shapes."""
    set_fft_threads(1)
    _WORKER.update(method=method, gmap=gmap)


def _null_scores_in_worker(part) -> list[float]:
    shape, which = part
    with one_opencv_thread():
        return _WORKER["method"].null_scores(_WORKER["gmap"], shape, which)
