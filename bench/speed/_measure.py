"""``groundmap speed``: how fast each method builds and locates, against OpenCV in the same run.

For every method the survey is mosaiced once (timed: ``map_build_s``);
then, for every crop, the same ``repeat`` query crops are located over the
whole map, in a tracking window and by ``cv2.matchTemplate``
(:mod:`bench.speed._crops`); the first method also tracks the query frames
replayed as a path (:mod:`bench.speed._replay`) and has its map build timed
as users run it (:mod:`bench.speed._build_timing`). The machine and the peak
memory come from :mod:`bench._machine`; :func:`bench.speed._targets.check_targets`
reads the report against the targets. This module only runs them in order.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ... import methods
from ...datasets._mcap_io import read_session
from ...errors import UserError
from .._crops import centred_crop, parse_crop
from .._machine import PeakMemory, machine
from .._matrix import load_matrix
from .._truth import cut_centres_floor, map_relative_truth, survey_true_poses
from ._build_timing import build_both_ways
from ._crops import TRACKING_RADIUS_PX, exhaustive_twin, measure_crop, sample_indices, timed
from ._replay import track_throughput
from ._targets import check_targets
from ._tracking import hypothesis_tracking_speed

DEFAULT_REPEAT = 10
SEED = 0


def default_methods() -> list[str]:
    """The default method first, then every other registered method."""
    return [methods.DEFAULT_METHOD] + [n for n in methods.names() if n != methods.DEFAULT_METHOD]


def default_dataset_paths(*, progress: bool = True) -> tuple[Path, Path]:
    """Survey and queries of the bench's default dataset (``data/default``), recorded when missing."""
    from .._runner import ensure_recorded  # the bench's runner (pandas): only when needed

    matrix = load_matrix()
    spec = next((d for d in matrix.datasets if d.name == "default"), matrix.datasets[0])
    ensure_recorded(spec, progress=progress)
    return Path(spec.survey), Path(spec.queries)


def measure_speed(survey_path, queries_path, *, method_names: list[str], crops: list[str],
                  repeat: int = DEFAULT_REPEAT, tolerance_mm: float = 10.0,
                  radius_px: float = TRACKING_RADIUS_PX, track: bool = True, builds: bool = True,
                  progress: bool = True) -> dict:
    """Run the whole measurement; the JSON report of ``groundmap speed --json``.

    Parameters
    ----------
    survey_path, queries_path : path-like
        Survey to build the maps from; queries (with true poses) to crop.
    method_names : list of str
        Registered methods; the first one also tracks the replayed path.
    crops : list of str
        ``HxW`` crops centred on the query images.
    repeat : int
        Query crops timed per method and crop (medians are reported).
    tolerance_mm : float
        An answer within this distance of the truth counts as correct.
    radius_px : float
        Tracking window of the per-crop tracking locates (default: the
        tracker's window for a ``bench.speed_crops.PRIOR_JITTER_PX`` prediction error).
    track : bool
        Also measure the tracking throughput on the replayed path.
    builds : bool
        Also time the first method's map build through ``groundmap map build``
        and through a plain script, each a fresh process
        (:func:`bench.speed._build_timing.build_both_ways`).
    progress : bool
        Progress bar on stderr.

    Returns
    -------
    dict
        ``machine``, ``survey``, ``queries``, ``repeat``, ``tolerance_mm``,
        ``tracking_radius_px``, ``results`` (one row per method and crop:
        ``method, crop, queries, map_build_s, calibrate_s`` (the part of the
        build that set the located thresholds; None for a method without),
        ``first_global_ms, global_ms,
        tracking_ms, baseline_ms, ratio, global_correct, tracking_correct,
        baseline_correct, exhaustive_agreement, peak_rss_mb`` — the
        agreement only for the first method, the peak while that method ran,
        sessions included), ``track`` (or None), ``peak_rss_mb`` (of this
        process over the whole run, not of recording a missing default
        dataset), ``peak_total_mb`` (the run's peak with its worker
        processes, :class:`PeakMemory`; the target is read against it),
        ``builds`` (or None: ``method, cli_s, library_s``),
        ``load_average_end``, ``seconds`` and ``targets``
        (:func:`check_targets`).
    """
    if repeat < 1:
        raise UserError(f"--repeat {repeat}: must be at least 1")
    for crop in crops:
        parse_crop(crop)
    instances = [methods.get(name) for name in method_names]
    machine_info = machine()   # before the run loads the machine
    start = time.perf_counter()
    with PeakMemory() as memory:
        survey, queries = _read_sessions(survey_path, queries_path)
        indices = sample_indices(len(queries), repeat)
        rows, track_report = [], None
        with tqdm(total=len(instances) * (1 + len(crops)) + int(track), unit="step", desc="speed",
                  file=sys.stderr, disable=not progress, dynamic_ncols=True) as bar:
            for position, method in enumerate(instances):
                memory.restart()
                bar.set_postfix_str(f"{method.name}: map")
                gmap, build_s = timed(lambda: method.build_map(survey))
                bar.update(1)
                method_rows = _crop_rows(method, gmap, survey, queries, indices, crops, bar=bar,
                                         tolerance_px=tolerance_mm / survey.mm_per_px, radius_px=radius_px,
                                         exhaustive=position == 0)
                if track and position == 0:
                    bar.set_postfix_str(f"{method.name}: track")
                    track_report = track_throughput(method, gmap, survey, queries)
                    track_report["hypotheses"] = hypothesis_tracking_speed(method, gmap, survey_path, survey,
                                                                           progress=progress)
                    bar.update(1)
                del gmap
                method_peak = round(memory.peak_mb(), 1)
                rows += [{**row, "map_build_s": round(build_s / 1e3, 3), "peak_rss_mb": method_peak}
                         for row in method_rows]
        report = {"machine": machine_info, "survey": str(survey_path), "queries": str(queries_path),
                  "repeat": len(indices), "tolerance_mm": tolerance_mm, "tracking_radius_px": radius_px,
                  "results": rows, "track": track_report, "peak_rss_mb": round(memory.overall_mb, 1),
                  "peak_total_mb": round(memory.total_mb, 1),
                  "builds": ({"method": instances[0].name, **build_both_ways(instances[0].name, survey_path)}
                             if builds and instances else None),
                  "load_average_end": round(os.getloadavg()[0], 2), "seconds": round(time.perf_counter() - start, 1)}
    report["targets"] = check_targets(report)
    return report


def _read_sessions(survey_path, queries_path):
    """The survey (with its scale) and the queries (with their true poses), or a :class:`UserError`."""
    survey = read_session(survey_path)
    queries = read_session(queries_path)
    if survey.mm_per_px is None:
        raise UserError(f"{survey_path}: the survey does not record its scale (mm_per_px)")
    if np.isnan(queries.poses_array()).any():
        raise UserError(f"{queries_path}: every query needs its true pose to judge the answers")
    return survey, queries


def _crop_rows(method, gmap, survey, queries, indices, crops, *, bar, tolerance_px: float, radius_px: float,
               exhaustive: bool) -> list[dict]:
    """One row per crop of one method's map (:func:`bench.speed._crops.measure_crop`), judged on the truth."""
    survey_poses, _ = survey_true_poses(survey)
    shape = queries.frames[0].image.shape[:2]
    twin = exhaustive_twin(method) if exhaustive else None
    rows = []
    for crop_index, crop in enumerate(crops):
        bar.set_postfix_str(f"{method.name}: {crop}")
        cut = centred_crop(*parse_crop(crop), shape)
        centres = cut_centres_floor(queries.poses_array(), cut.centre_offset(shape),
                                    queries.mm_per_px or survey.mm_per_px)
        truth = map_relative_truth(centres, survey_poses, gmap.placements, gmap.frame_size, gmap.mm_per_px)
        row = measure_crop(method, gmap, queries, truth, indices, crop, tolerance_px=tolerance_px,
                           radius_px=radius_px, rng=np.random.default_rng([SEED, crop_index]), exhaustive=twin)
        rows.append({**row, "calibrate_s": gmap.meta.get("calibrate_s")})
        bar.update(1)
    return rows
