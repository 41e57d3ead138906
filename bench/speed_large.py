"""``groundmap speed --large``: a 10 m × 10 m floor beside the default floor, in the same run (issue 19).

For each floor the map is built by ``groundmap map build`` in a child
process (wall time, and the peak resident memory of that process and its
workers, sampled every :data:`SAMPLE_S`), then located in another child
process, which reads the map file as a user's program would (a large map
lazily, in tiles): ``repeat`` crops of 120×160 centred on query images
spread over the queries, each located over the whole map (``global_ms``)
and in the ±10 px tracking window of ``groundmap speed`` around the true
place moved by a few pixels (``tracking_ms``), and judged against the
bench's map-relative truth (within 10 mm). The first global locate, which
builds the per-map caches (the place index's LSH tables, the reduced maps),
is timed apart. On the default floor the map is located both ways, with
the place index and over the whole map, and the index's answers are
compared with the exhaustive search's (``= exhaustive``, as ``groundmap
speed`` checks it).

The large floor (:data:`LARGE_PLAN`: 36 columns × 70 stops, 2,520 survey
frames, 10.1 m × 9.9 m of stops) is recorded into ``--large-dir`` the
first time (~2.5 min and ~2.7 GB here).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil

from groundmap.datasets.errors import UserError
from groundmap.datasets.plan import SurveyPlan

from .machine import machine, tree_rss_mb, with_descendants

#: The large floor's survey: the thesis's stop steps (280 mm × 140 mm) over 10 m × 10 m.
LARGE_PLAN = SurveyPlan(columns=36, stops=70)
LARGE_DIR = Path("data/large")
CROP = (120, 160)
TOLERANCE_MM = 10.0
TRACKING_RADIUS_PX = 10.0
PRIOR_JITTER_PX = 3
#: How often a child's resident memory (with its own children) is sampled.
SAMPLE_S = 0.05


def ensure_large(directory: Path, *, progress: bool) -> tuple[Path, Path]:
    """Survey and queries of the large floor in ``directory``, recorded when missing."""
    from tqdm import tqdm

    from groundmap.datasets.synthetic.dataset import planned_frames, record_dataset

    survey, queries = directory / "survey.mcap", directory / "queries.mcap"
    if not (survey.exists() and queries.exists()):
        with tqdm(total=planned_frames(LARGE_PLAN, offmap=0), unit="frame", desc="large floor", file=sys.stderr,
                  disable=not progress) as bar:
            record_dataset(directory, plan=LARGE_PLAN, offmap=0, progress=bar.update)
    return survey, queries


def run_child(argv: list[str]) -> tuple[str, float, float]:
    """Run ``argv``; its stdout, wall seconds and peak resident MB (it and its children, sampled)."""
    start = time.perf_counter()
    with tempfile.TemporaryFile("w+") as out:
        child = subprocess.Popen(argv, stdout=out, stderr=subprocess.PIPE, text=True)
        process, peak = psutil.Process(child.pid), 0.0
        while child.poll() is None:
            peak = max(peak, tree_rss_mb(with_descendants(process)))
            time.sleep(SAMPLE_S)
        seconds = time.perf_counter() - start
        errors = child.stderr.read()
        if child.returncode:
            raise UserError(f"{' '.join(argv[-6:])}: failed ({errors.strip().splitlines()[-1:]})")
        out.seek(0)
        return out.read(), seconds, peak


def groundmap_argv(*args: str) -> list[str]:
    """``groundmap ARGS`` with this interpreter."""
    return [sys.executable, "-c", "import sys; from groundmap.bench.main import main; sys.exit(main())", *args]


def prepare_crops(survey_path: Path, queries_path: Path, map_path: Path, repeat: int, out: Path) -> None:
    """Query crops, their map-relative truth and tracking priors, for the locate child (``.npz``)."""
    from groundmap.datasets import read_session
    from groundmap.methods.map import GroundMap

    from .crops import centred_crop
    from .speed_crops import sample_indices
    from .truth import cut_centres_floor, map_relative_truth, survey_true_poses

    survey_poses, _ = survey_true_poses(read_session(survey_path))
    queries = read_session(queries_path)
    gmap = GroundMap.load(map_path)
    shape = queries.frames[0].image.shape[:2]
    cut = centred_crop(*CROP, shape)
    centres = cut_centres_floor(queries.poses_array(), cut.centre_offset(shape), queries.mm_per_px)
    truth = map_relative_truth(centres, survey_poses, gmap.placements, gmap.frame_size, gmap.mm_per_px)
    indices = sample_indices(len(queries), repeat)
    rng = np.random.default_rng(0)
    np.savez(out, crops=np.stack([cut.apply(queries.frames[i].image) for i in indices]), truth=truth[indices],
             priors=truth[indices] + rng.integers(-PRIOR_JITTER_PX, PRIOR_JITTER_PX + 1, (len(indices), 2)),
             tolerance_px=TOLERANCE_MM / gmap.mm_per_px)


def locate_child(map_path: str, crops_path: str, method_name: str, settings: str, exhaustive: bool) -> dict:
    """In the locate child: times and correct shares of global and tracking locates (see module docstring)."""
    import resource

    from groundmap import methods
    from groundmap.methods.core.threads import one_opencv_thread
    from groundmap.methods.map import GroundMap

    data = np.load(crops_path)
    crops, truth, priors, tolerance = data["crops"], data["truth"], data["priors"], float(data["tolerance_px"])
    method = methods.get(method_name, **json.loads(settings))
    start = time.perf_counter()
    gmap = GroundMap.load(map_path)
    load_s = time.perf_counter() - start

    def place(estimate):
        return (estimate.x_px, estimate.y_px) if estimate.located else (np.nan, np.nan)

    def timed(call):
        answers, ms = [], []
        for k in range(len(crops)):
            begin = time.perf_counter()
            answers.append(place(call(k)))
            ms.append((time.perf_counter() - begin) * 1e3)
        return np.array(answers), ms

    def share(answers, reference, within):
        return round(float(np.mean(np.hypot(*(answers - reference).T) <= within)), 3)

    with one_opencv_thread():
        begin = time.perf_counter()
        method.locate(gmap, crops[0])
        first_s = time.perf_counter() - begin
        found, global_ms = timed(lambda k: method.locate(gmap, crops[k]))
        tracked, tracking_ms = timed(lambda k: method.locate(gmap, crops[k], near=tuple(priors[k]),
                                                             radius_px=TRACKING_RADIUS_PX))
    report = {"load_s": round(load_s, 2), "first_global_s": round(first_s, 2),
              "global_ms": round(float(np.median(global_ms)), 2), "tracking_ms": round(float(np.median(tracking_ms)), 3),
              "global_correct": share(found, truth, tolerance), "tracking_correct": share(tracked, truth, tolerance),
              "queries": len(crops), "tiled": gmap.is_tiled(), "map_px": list(gmap.shape),
              "index_keypoints": int(len(gmap.extras.get("place_xy", ()))),
              "tiles_read": gmap.features.cache.reads if gmap.is_tiled() else None,
              "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)}
    if exhaustive:
        twin = methods.get(method_name, **{**json.loads(settings), "coarse_levels": 0, "global_search": "whole"})
        full = np.array([place(twin.locate(gmap, crop)) for crop in crops])
        report["exhaustive_agreement"] = share(found, full, 0.5)
    return report


def measure_floor(name: str, survey: Path, queries: Path, method: str, work: Path, repeat: int,
                  locates: list[tuple[str, dict, bool]]) -> list[dict]:
    """Build one floor's map in a child process, then locate it in one child per ``(label, settings, exhaustive)``."""
    map_path = work / f"{name}.gmap"
    _, build_s, build_mb = run_child(groundmap_argv("map", "build", "--method", method, "--survey", str(survey),
                                                    "--out", str(map_path), "--set", "global_search=index"))
    crops = work / f"{name}-crops.npz"
    prepare_crops(survey, queries, map_path, repeat, crops)
    rows = []
    for label, settings, exhaustive in locates:
        argv = [sys.executable, "-m", "groundmap.bench.speed_large", str(map_path), str(crops), method,
                json.dumps(settings), "1" if exhaustive else "0"]
        out, _, locate_mb = run_child(argv)
        rows.append({"floor": name, "search": label, "method": method, "build_s": round(build_s, 1),
                     "build_peak_mb": round(build_mb, 1), "locate_peak_mb": round(locate_mb, 1),
                     "map_mb": round(map_path.stat().st_size / 2 ** 20, 1), **json.loads(out)})
    return rows


def measure_large(default: tuple[Path, Path], large_dir: Path, *, method: str, repeat: int,
                  progress: bool) -> dict:
    """The report of ``groundmap speed --large``: one row per floor and global search."""
    large = ensure_large(large_dir, progress=progress)
    info = machine()
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="groundmap-large-") as tmp:
        work = Path(tmp)
        rows = measure_floor("default", *default, method, work, repeat,
                             [("index", {"global_search": "index"}, True), ("whole", {"global_search": "whole"}, False)])
        rows += measure_floor("large", *large, method, work, repeat, [("index", {"global_search": "auto"}, False)])
    return {"machine": info, "method": method, "crop": f"{CROP[0]}x{CROP[1]}", "repeat": repeat,
            "tolerance_mm": TOLERANCE_MM, "tracking_radius_px": TRACKING_RADIUS_PX, "rows": rows,
            "load_average_end": round(os.getloadavg()[0], 2), "seconds": round(time.perf_counter() - start, 1)}


def format_large(report: dict) -> str:
    """The large-floor report as a markdown table."""
    head = ("| floor | global search | build s | build peak GB | map MB | locate peak GB | global ms | "
            "first global s | global correct | tracking ms | tracking correct | = exhaustive |")
    lines = [head, "|" + " --- |" * (head.count("|") - 1)]
    for r in report["rows"]:
        agreement = r.get("exhaustive_agreement")
        lines.append(f"| {r['floor']} | {r['search']} | {r['build_s']:.0f} | {r['build_peak_mb'] / 1024:.2f} | "
                     f"{r['map_mb']:.0f} | {r['locate_peak_mb'] / 1024:.2f} | {r['global_ms']:.2f} | "
                     f"{r['first_global_s']:.1f} | {r['global_correct']:.3f} | {r['tracking_ms']:.2f} | "
                     f"{r['tracking_correct']:.3f} | {'-' if agreement is None else f'{agreement:.3f}'} |")
    m = report["machine"]
    lines += ["", f"{report['method']}, {report['repeat']} crops of {report['crop']} per row (medians); tracking "
                  f"window ±{report['tracking_radius_px']:g} px; correct = within {report['tolerance_mm']:g} mm",
              f"machine: {m['cpu_model']}, {m['cpus']} CPUs, load average {m['load_average']:g} at the start and "
              f"{report['load_average_end']:g} at the end; total {report['seconds']:.0f} s"]
    return "\n".join(lines)


if __name__ == "__main__":      # the locate child of :func:`measure_floor`
    print(json.dumps(locate_child(*sys.argv[1:5], sys.argv[5] == "1")))
