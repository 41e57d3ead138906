"""``groundmap speed``: how fast each method builds and locates, against OpenCV in the same run (issue 6).

For every method the survey is mosaiced once (timed: ``map_build_s``);
then, for every crop, the same ``repeat`` query crops are located

* over the whole map (``global_ms``; the first call, which also builds the
  method's per-map caches such as spectra, is timed apart as
  ``first_global_ms``),
* in a tracking window around the true place moved by up to
  :data:`PRIOR_JITTER_PX` px (``tracking_ms``), of the size
  :class:`methods.tracking.tracker.Tracker` opens when its predictions are off by that
  much (``Tracker.radius_for``),
* and by the baseline ``cv2.matchTemplate(TM_CCORR_NORMED)`` of the gray
  crop on the same map's gray mosaic (``baseline_ms``), so that
  ``ratio = global_ms / baseline_ms`` compares like with like on this machine.

Each kind is timed in its own loop over the crops.

Each answer is also judged against the map-relative truth of the bench
(:mod:`bench.truth`), so a fast method that got worse shows, and the first
method's global answers are compared with its exhaustive search (the same
config with ``coarse_levels = 0``). Finally the first method tracks the
query frames replayed as a path (a serpentine through the columns) with
:func:`methods.tracking.run.run_track`, writing its MCAP as ``groundmap track`` does,
for a frames-per-second figure: with a whole-map search worker per core
(``--workers``) and in one process. :func:`check_targets` reads the report
against the targets of issue 6.
"""

from __future__ import annotations

import contextlib
import math
import os
import platform
import resource
import sys
import tempfile
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import psutil
import scipy
from tqdm import tqdm

from groundmap import methods
from groundmap.datasets.errors import UserError
from groundmap.datasets.mcap_io import read_session
from groundmap.datasets.plan import plan_of
from groundmap.datasets.session import Frame, Session
from groundmap.methods.core.features import to_gray
from groundmap.methods.core.threads import core_budget
from groundmap.methods.core.threads import one_opencv_thread
from groundmap.methods.tracking.pool import GlobalSearches
from groundmap.methods.tracking.run import TrackSummary, run_track
from groundmap.methods.tracking.tracker import (DEFAULT_MIN_CONFIDENCE, DEFAULT_MIN_SCORE_RATIO, DEFAULT_RADIUS_PX,
                                                DEFAULT_WIDE_RADIUS_PX, Tracker)
from groundmap.methods.tracking.writer import TrackWriter

from .crops import centred_crop, parse_crop
from .matrix import load_matrix
from .build_timing import build_both_ways
from .truth import cut_centres_floor, map_relative_truth, survey_true_poses

DEFAULT_REPEAT = 10
#: The tracking prior is the true place moved by a whole number of px up to this, per axis
#: (a constant-velocity prediction at 30 Hz of a robot that brakes or turns gently).
PRIOR_JITTER_PX = 3
#: Half-size of the tracking window timed per crop: the one the tracker opens for that error.
TRACKING_RADIUS_PX = Tracker.radius_for(PRIOR_JITTER_PX)
#: An answer within this distance (px) of the exhaustive search's agrees with it.
AGREEMENT_PX = 0.5
#: Issue 6's targets, for the first method on this crop.
TARGET_CROP = "120x160"
TARGET_RATIO = 0.1
TARGET_TRACKING_MS = 1.0
TARGET_FPS = 200.0
TARGET_BUILD_S = 5.0
#: Issue 16: the default survey's map build, through ``groundmap map build`` and through a plain script.
TARGET_BUILD_BOTH_WAYS_S = 8.0
TARGET_PEAK_MB = 2048.0
SEED = 0
#: How often (s) :class:`PeakMemory` sums the resident memory of this process and its workers.
MEMORY_SAMPLE_S = 0.02
#: How often (s) it lists them anew: a worker counts from at most this long after it starts (a
#: worker lives for seconds; starting alone takes 1.5–2 s here).
MEMORY_LIST_S = 0.5
#: Frame interval of the replayed path (30 Hz): only the constant-velocity prediction reads it.
REPLAY_INTERVAL_NS = 33_333_333
REPLAY_START_NS = 1_700_000_000_000_000_000


def default_methods() -> list[str]:
    """The default method first, then every other registered method."""
    return [methods.DEFAULT_METHOD] + [n for n in methods.names() if n != methods.DEFAULT_METHOD]


def default_dataset_paths(*, progress: bool = True) -> tuple[Path, Path]:
    """Survey and queries of the bench's default dataset (``data/default``), recorded when missing."""
    from .runner import ensure_recorded   # the bench's runner (pandas): only when needed

    matrix = load_matrix()
    spec = next((d for d in matrix.datasets if d.name == "default"), matrix.datasets[0])
    ensure_recorded(spec, progress=progress)
    return Path(spec.survey), Path(spec.queries)


class PeakMemory:
    """Peak resident memory per phase of the run, and over the whole run with its worker processes.

    This process's own peak is its ``ru_maxrss``; Linux lets a process
    restart that high-water mark (``/proc/self/clear_refs``, value 5), so
    each method's peak is its own (elsewhere a phase's peak is the process's
    peak so far). Worker processes (a map build's calibration workers, the
    tracker's search workers) cannot be read that way: a spawned child's
    ``ru_maxrss`` starts at its parent's size when it was forked. So a
    thread sums the resident memory of this process and all its descendants
    every :data:`MEMORY_SAMPLE_S` (psutil; the descendants listed every
    :data:`MEMORY_LIST_S`) and keeps the largest sum, the run's peak (a
    spike shorter than the interval can be missed). Use as a
    context manager, which starts and stops the thread.
    """

    def __init__(self):
        self.overall_mb = 0.0
        self.tree_mb = 0.0
        self._stop = threading.Event()
        self._sampler = threading.Thread(target=self._sample, name="peak-memory", daemon=True)
        self.restart()

    def __enter__(self) -> "PeakMemory":
        self._sampler.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._sampler.join()

    def _sample(self) -> None:
        me = psutil.Process()
        processes, listed = [me], -math.inf
        while not self._stop.wait(MEMORY_SAMPLE_S):
            # listing the descendants scans every process of the machine (~0.6 ms): not every sample
            if time.monotonic() - listed >= MEMORY_LIST_S:
                with contextlib.suppress(psutil.Error):
                    processes = [me, *me.children(recursive=True)]
                listed = time.monotonic()
            total = 0
            for process in processes:
                with contextlib.suppress(psutil.Error):   # a worker may have ended since it was listed
                    total += process.memory_info().rss
            self.tree_mb = max(self.tree_mb, total / 2 ** 20)

    @staticmethod
    def _now_mb() -> float:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0   # KiB on Linux

    def restart(self) -> None:
        """Begin a new phase (the peak so far counts towards :attr:`overall_mb`)."""
        self.peak_mb()
        try:
            Path("/proc/self/clear_refs").write_text("5")
        except OSError:
            pass

    def peak_mb(self) -> float:
        """Peak of the current phase, MB."""
        value = self._now_mb()
        self.overall_mb = max(self.overall_mb, value)
        return value

    @property
    def total_mb(self) -> float:
        """Peak of the run, worker processes included: the sampled sum, at least this process's peak."""
        return max(self.tree_mb, self.overall_mb)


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


def _timed(call):
    start = time.perf_counter()
    result = call()
    return result, (time.perf_counter() - start) * 1e3


def _each(call, images, priors) -> tuple[list, list[float]]:
    """``call(image, prior)`` for every crop: the answers and the ms each took."""
    answers, times = [], []
    for image, prior in zip(images, priors):
        answer, ms = _timed(lambda: call(image, prior))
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
        _, first_ms = _timed(lambda: method.locate(gmap, images[0]))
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


def serpentine_order(poses: np.ndarray, survey: Session) -> np.ndarray:
    """Query indices along a serpentine: lane by lane in x, down one lane and up the next.

    Lanes are the survey's columns and the midlines between them (half a
    column step apart); within a lane the path runs along +y, then −y in the
    next lane, as a robot driving the survey's columns would.
    """
    plan = plan_of(survey)
    half_step = plan.column_step_mm / 2000.0
    lanes = np.round((poses[:, 0] - plan.origin_x_m) / half_step).astype(int)
    order = []
    for rank, lane in enumerate(np.unique(lanes)):
        members = np.flatnonzero(lanes == lane)
        members = members[np.argsort(poses[members, 1], kind="stable")]
        order.extend(members if rank % 2 == 0 else members[::-1])
    return np.asarray(order, int)


def replay_frames(queries: Session, order: np.ndarray) -> list[Frame]:
    """The queries in ``order`` as one recording at 30 Hz (new stamps, the queries' true poses)."""
    return [Frame(index=k, stamp_ns=REPLAY_START_NS + k * REPLAY_INTERVAL_NS, image=queries.frames[i].image,
                  pose=queries.frames[i].pose) for k, i in enumerate(order)]


def track_throughput(method, gmap, survey: Session, queries: Session, *, radius_px: float = DEFAULT_RADIUS_PX,
                     wide_radius_px: float = DEFAULT_WIDE_RADIUS_PX,
                     min_confidence: float = DEFAULT_MIN_CONFIDENCE,
                     min_score_ratio: float = DEFAULT_MIN_SCORE_RATIO) -> dict:
    """Frames per second of ``groundmap track`` (locating and writing its MCAP) over the replayed path.

    Run as ``groundmap track --workers N`` runs a session, with a whole-map
    search worker per core of this process's budget (:class:`GlobalSearches`,
    timed once started: ``workers_start_s`` apart), and as its default does,
    in one process (``one_process``). Both runs must give the same answers.
    """
    poses = queries.poses_array()
    if np.isnan(poses[:, :2]).any():
        raise UserError("queries: every query needs a pose to be replayed as a path")
    frames = replay_frames(queries, serpentine_order(poses, survey))

    def run(searches=None) -> TrackSummary:
        tracker = Tracker(method, gmap, radius_px=radius_px, wide_radius_px=wide_radius_px,
                          min_confidence=min_confidence, min_score_ratio=min_score_ratio)
        with tempfile.TemporaryDirectory(prefix="groundmap-speed-") as folder:
            with TrackWriter(Path(folder) / "track.mcap", gmap) as writer:
                return run_track(frames, tracker, writer=writer, progress=False, searches=searches)

    alone = run()
    workers, start_s, summary = core_budget(), None, alone
    if workers > 1:
        start = time.perf_counter()
        with GlobalSearches(method, gmap, workers) as searches:
            searches.wait_started()
            start_s = time.perf_counter() - start
            summary = run(searches)
        if [s.estimate for s in summary.steps] != [s.estimate for s in alone.steps]:
            raise RuntimeError("groundmap track gave other answers with search workers than in one process")
    return {"method": method.name, "radius_px": radius_px, "wide_radius_px": wide_radius_px,
            "min_confidence": min_confidence, "min_score_ratio": min_score_ratio,
            "search_workers": workers if workers > 1 else 0, **summary.to_dict(),
            "workers_start_s": None if start_s is None else round(start_s, 2),
            "one_process": alone.to_dict() if workers > 1 else None}


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux), else what :mod:`platform` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict:
    """What the numbers were measured on, and how busy it was (1-minute load average at the start)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:   # not on Linux
        cores = os.cpu_count()
    return {"cpus": os.cpu_count(), "usable_cpus": cores, "cpu_model": cpu_model(),
            "load_average": round(os.getloadavg()[0], 2), "platform": platform.platform(),
            "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
            "opencv": cv2.__version__}


def check_targets(report: dict) -> list[dict]:
    """Issue 6's targets read against a report: ``{"target", "limit", "measured", "met"}`` each.

    The per-crop targets use the first method's :data:`TARGET_CROP` row (absent
    when that crop was not measured); "same answers as the exhaustive search"
    needs that row's ``exhaustive_agreement``.
    """
    rows = [r for r in report["results"] if r["method"] == report["results"][0]["method"]] if report["results"] else []
    row = next((r for r in rows if r["crop"] == TARGET_CROP), None)
    out = []

    def add(target: str, limit: str, measured, met: bool) -> None:
        out.append({"target": target, "limit": limit, "measured": measured, "met": bool(met)})

    if row is not None:
        add(f"global locate / cv2 ({row['method']}, {TARGET_CROP})", f"<= {TARGET_RATIO:g}", row["ratio"],
            row["ratio"] is not None and row["ratio"] <= TARGET_RATIO)
        if row["exhaustive_agreement"] is not None:
            add("global answers = exhaustive search", "1.0", row["exhaustive_agreement"],
                row["exhaustive_agreement"] >= 1.0)
        add(f"tracking locate ms ({TARGET_CROP})", f"<= {TARGET_TRACKING_MS:g}", row["tracking_ms"],
            row["tracking_ms"] <= TARGET_TRACKING_MS)
    if rows:
        add("map build s", f"<= {TARGET_BUILD_S:g}", rows[0]["map_build_s"], rows[0]["map_build_s"] <= TARGET_BUILD_S)
    for way, label in (("cli_s", "groundmap map build"), ("library_s", "a plain script")):
        if report.get("builds"):
            measured = report["builds"][way]
            add(f"map build s through {label} ({report['builds']['method']})", f"<= {TARGET_BUILD_BOTH_WAYS_S:g}",
                measured, measured <= TARGET_BUILD_BOTH_WAYS_S)
    if report["track"]:
        workers = report["track"].get("search_workers") or 0
        add("groundmap track frames/s" + (f" (--workers {workers})" if workers else ""), f">= {TARGET_FPS:g}",
            report["track"]["fps"], report["track"]["fps"] >= TARGET_FPS)
    add("peak memory MB", f"<= {TARGET_PEAK_MB:g}", report["peak_total_mb"], report["peak_total_mb"] <= TARGET_PEAK_MB)
    return out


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
        tracker's window for a :data:`PRIOR_JITTER_PX` prediction error).
    track : bool
        Also measure the tracking throughput on the replayed path.
    builds : bool
        Also time the first method's map build through ``groundmap map build``
        and through a plain script, each a fresh process
        (:func:`bench.build_timing.build_both_ways`).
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
        survey = read_session(survey_path)
        queries = read_session(queries_path)
        if survey.mm_per_px is None:
            raise UserError(f"{survey_path}: the survey does not record its scale (mm_per_px)")
        poses = queries.poses_array()
        if np.isnan(poses).any():
            raise UserError(f"{queries_path}: every query needs its true pose to judge the answers")
        survey_poses, _ = survey_true_poses(survey)
        indices = sample_indices(len(queries), repeat)
        tolerance_px = tolerance_mm / survey.mm_per_px
        rows, track_report = [], None
        with tqdm(total=len(instances) * (1 + len(crops)) + int(track), unit="step", desc="speed",
                  file=sys.stderr, disable=not progress, dynamic_ncols=True) as bar:
            for position, method in enumerate(instances):
                memory.restart()
                bar.set_postfix_str(f"{method.name}: map")
                gmap, build_s = _timed(lambda: method.build_map(survey))
                bar.update(1)
                for crop_index, crop in enumerate(crops):
                    bar.set_postfix_str(f"{method.name}: {crop}")
                    cut = centred_crop(*parse_crop(crop), queries.frames[0].image.shape[:2])
                    centres = cut_centres_floor(poses, cut.centre_offset(queries.frames[0].image.shape[:2]),
                                                queries.mm_per_px or survey.mm_per_px)
                    truth = map_relative_truth(centres, survey_poses, gmap.placements, gmap.frame_size,
                                               gmap.mm_per_px)
                    row = measure_crop(method, gmap, queries, truth, indices, crop, tolerance_px=tolerance_px,
                                       radius_px=radius_px, rng=np.random.default_rng([SEED, crop_index]),
                                       exhaustive=exhaustive_twin(method) if position == 0 else None)
                    rows.append({**row, "map_build_s": round(build_s / 1e3, 3),
                                 "calibrate_s": gmap.meta.get("calibrate_s")})
                    bar.update(1)
                if track and position == 0:
                    bar.set_postfix_str(f"{method.name}: track")
                    track_report = track_throughput(method, gmap, survey, queries)
                    bar.update(1)
                del gmap
                method_peak = round(memory.peak_mb(), 1)
                for row in rows[-len(crops):]:
                    row["peak_rss_mb"] = method_peak
        report = {"machine": machine_info, "survey": str(survey_path), "queries": str(queries_path),
                  "repeat": len(indices), "tolerance_mm": tolerance_mm, "tracking_radius_px": radius_px,
                  "results": rows, "track": track_report, "peak_rss_mb": round(memory.overall_mb, 1),
                  "peak_total_mb": round(memory.total_mb, 1),
                  "builds": ({"method": instances[0].name, **build_both_ways(instances[0].name, survey_path)}
                             if builds and instances else None),
                  "load_average_end": round(os.getloadavg()[0], 2), "seconds": round(time.perf_counter() - start, 1)}
    report["targets"] = check_targets(report)
    return report
