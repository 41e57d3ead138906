"""``groundmap speed --large``: the default method's cost as the floor grows, each floor in child processes.

Floors: the bench's default floor (9 × 17 stops, about 6 m²) and square
synthetic floors of the sides asked for (``--large-sides``, default 5 and
10 m: 25 m² and 100 m²), recorded into ``--large-dir`` the first time with
the thesis's stop steps (:func:`plan_for_side`: 36 × 70 stops, 2,520 survey
frames at 10 m). For each floor the map is built by ``groundmap map build``
in a child process (wall time, and the peak resident memory of the process
and its workers, sampled every :data:`SAMPLE_S`), then located in another
child (:mod:`bench.speed._large_locate`) that reads the map file as a user's
program does: ``repeat`` crops of 120×160 centred on query images spread
over the queries, each over the whole map at the map's heading, over the
whole map turned to a seeded heading, and in the ±10 px tracking window,
judged within 10 mm of the map-relative truth. :func:`large_targets` reads
the table against the targets, the growth of the global locate included.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

from ...datasets._plan import SurveyPlan
from ...errors import UserError
from .._machine import machine, tree_rss_mb, with_descendants
from ._large_locate import TRACKING_RADIUS_PX, prepare_crops

LARGE_DIR = Path("data/large")
#: Sides (m) of the square floors measured beside the default one.
DEFAULT_SIDES = (5.0, 10.0)
CROP = (120, 160)
TOLERANCE_MM = 10.0
#: How often a child's resident memory (with its own children) is sampled.
SAMPLE_S = 0.05
#: Targets on the largest floor: build s and GB, locate GB, global ms (map heading, any heading),
#: tracking ms, share right, false locations; and the growth of the global locate per doubled side.
TARGETS = {"build_s": 300.0, "build_gb": 2.0, "locate_gb": 1.0, "global_ms": 15.0, "any_heading_ms": 50.0,
           "tracking_ms": 1.5, "right": 0.99, "false": 0, "growth": 2.0}


def plan_for_side(side_m: float) -> SurveyPlan:
    """The survey of a square floor of ``side_m``: the thesis's steps of 280 mm × 140 mm, 3.6 columns
    and 7 stops per metre (36 × 70 at 10 m)."""
    if not 1.0 <= side_m <= 40.0:
        raise UserError(f"--large-sides {side_m:g}: need sides of 1 to 40 m")
    return SurveyPlan(columns=round(3.6 * side_m), stops=round(7.0 * side_m))


def surveyed_m2(plan: SurveyPlan) -> float:
    """Floor area a grid survey covers: its columns times its stops, each a step wide."""
    return plan.columns * plan.column_step_mm / 1000.0 * plan.stops * plan.stop_step_mm / 1000.0


def ensure_floor(directory: Path, plan: SurveyPlan, *, progress: bool) -> tuple[Path, Path]:
    """Survey and queries of a floor of ``plan`` in ``directory``, recorded when missing."""
    from tqdm import tqdm

    from ...datasets.synthetic._dataset import planned_frames, record_dataset

    survey, queries = directory / "survey.mcap", directory / "queries.mcap"
    if not (survey.exists() and queries.exists()):
        with tqdm(total=planned_frames(plan, offmap=0), unit="frame", desc=f"floor {directory.name}",
                  file=sys.stderr, disable=not progress) as bar:
            record_dataset(directory, plan=plan, offmap=0, progress=bar.update)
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
    return [sys.executable, "-c", "import sys; from groundmap.cli._main import main; sys.exit(main())", *args]


def measure_floor(name: str, area_m2: float, survey: Path, queries: Path, method: str, work: Path,
                  repeat: int) -> dict:
    """Build one floor's map in a child process, then locate on it in another (one row of the report)."""
    map_path = work / f"{name}.gmap"
    _, build_s, build_mb = run_child(groundmap_argv("map", "build", "--method", method, "--survey", str(survey),
                                                    "--out", str(map_path)))
    crops = work / f"{name}-crops.npz"
    prepare_crops(survey, queries, map_path, repeat, CROP, TOLERANCE_MM, crops)
    out, _, locate_mb = run_child([sys.executable, "-m", "groundmap.bench.speed._large_locate", str(map_path),
                                   str(crops), method])
    return {"floor": name, "area_m2": round(area_m2, 1), "method": method, "tiles": _tiles(map_path), "build_s": round(build_s, 1),
            "build_peak_mb": round(build_mb, 1), "locate_peak_mb": round(locate_mb, 1),
            "map_mb": round(map_path.stat().st_size / 2 ** 20, 1), **json.loads(out)}


def _tiles(map_path: Path) -> int:
    """How many feature tiles the map file holds."""
    from ...methods._map import GroundMap

    gmap = GroundMap.load(map_path, lazy_bytes=0)
    rows, cols = gmap.features.tile_grid()
    return rows * cols


def measure_large(default: tuple[Path, Path], large_dir: Path, *, method: str, repeat: int,
                  sides: tuple[float, ...] = DEFAULT_SIDES, progress: bool) -> dict:
    """The report of ``groundmap speed --large``: one row per floor, the default floor first, and the targets."""
    from ...datasets import read_session
    from ...datasets._plan import plan_of

    floors = [("default", surveyed_m2(plan_of(read_session(default[0]))), *default)]
    for side in sides:
        plan = plan_for_side(side)
        floors.append((f"{side:g} m", surveyed_m2(plan),
                       *ensure_floor(large_dir / f"{side:g}m", plan, progress=progress)))
    info = machine()
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="groundmap-large-") as tmp:
        rows = [measure_floor(name, area, survey, queries, method, Path(tmp), repeat)
                for name, area, survey, queries in floors]
    report = {"machine": info, "method": method, "crop": f"{CROP[0]}x{CROP[1]}", "repeat": repeat,
              "tolerance_mm": TOLERANCE_MM, "tracking_radius_px": TRACKING_RADIUS_PX, "rows": rows,
              "load_average_end": round(os.getloadavg()[0], 2), "seconds": round(time.perf_counter() - start, 1)}
    report["targets"] = large_targets(rows)
    return report


def large_targets(rows: list[dict]) -> list[dict]:
    """The targets read against the largest floor (the last row), and the global locate's growth from the
    floor before it: ``{"target", "limit", "measured", "met"}`` each."""
    big, t = rows[-1], TARGETS
    right = min(big[kind]["right"] for kind in ("global", "any_heading", "tracking"))
    false = sum(big[kind]["false"] for kind in ("global", "any_heading", "tracking"))
    out = [("build s", f"<= {t['build_s']:g}", big["build_s"], big["build_s"] <= t["build_s"]),
           ("build peak GB", f"<= {t['build_gb']:g}", round(big["build_peak_mb"] / 1024, 2),
            big["build_peak_mb"] <= t["build_gb"] * 1024),
           ("locate peak GB", f"<= {t['locate_gb']:g}", round(big["locate_peak_mb"] / 1024, 2),
            big["locate_peak_mb"] <= t["locate_gb"] * 1024),
           ("global ms (map heading)", f"<= {t['global_ms']:g}", big["global"]["ms"], big["global"]["ms"] <= t["global_ms"]),
           ("global ms (any heading)", f"<= {t['any_heading_ms']:g}", big["any_heading"]["ms"],
            big["any_heading"]["ms"] <= t["any_heading_ms"]),
           ("tracking ms", f"<= {t['tracking_ms']:g}", big["tracking"]["ms"], big["tracking"]["ms"] <= t["tracking_ms"]),
           ("share right within 10 mm (every kind)", f">= {t['right']:g}", right, right >= t["right"]),
           ("false locations", f"= {t['false']}", false, false == t["false"])]
    if len(rows) >= 2:
        before = rows[-2]
        doublings = max(0.5 * math.log2(big["area_m2"] / before["area_m2"]), 1e-9)   # of the side
        growth = (big["global"]["ms"] / before["global"]["ms"]) ** (1.0 / doublings)
        out.append((f"global ms growth per doubled side ({before['floor']} to {big['floor']})",
                    f"<= {t['growth']:g}", round(growth, 2), growth <= t["growth"]))
    return [{"target": name, "limit": limit, "measured": value, "met": bool(met)} for name, limit, value, met in out]


def _tile_reads(row: dict) -> str:
    """``reads (of tiles)`` of a tiled map's tracking locate, ``-`` for a map read whole."""
    reads = row["tracking"].get("tile_reads")
    return "-" if reads is None else f"{reads:g} ({row['tiles']})"


def format_large(report: dict) -> str:
    """The report as a markdown table, a line on the run, and the targets."""
    head = ("| floor | m² | build s | build peak GB | map MB | locate peak GB | first global s | global ms | "
            "any heading ms | tracking ms | right: global | any heading | tracking | search right: global | any heading "
            "| false | tile reads (of) |")
    lines = [head, "|" + " --- |" * (head.count("|") - 1)]
    for r in report["rows"]:
        g, a, k = r["global"], r["any_heading"], r["tracking"]
        lines.append(f"| {r['floor']} | {r['area_m2']:g} | {r['build_s']:.0f} | {r['build_peak_mb'] / 1024:.2f} | "
                     f"{r['map_mb']:.0f} | {r['locate_peak_mb'] / 1024:.2f} | {r['first_global_s']:.1f} | "
                     f"{g['ms']:.2f} | {a['ms']:.2f} | {k['ms']:.2f} | {g['right']:.3f} | {a['right']:.3f} | "
                     f"{k['right']:.3f} | {g['search_right']:.3f} | {a['search_right']:.3f} | "
                     f"{g['false'] + a['false'] + k['false']} | {_tile_reads(r)} |")
    m = report["machine"]
    lines += ["", f"{report['method']}, {report['repeat']} crops of {report['crop']} per floor (medians); any "
                  f"heading: the same crops turned to seeded headings; tracking window "
                  f"±{report['tracking_radius_px']:g} px; right = located within {report['tolerance_mm']:g} mm",
              f"machine: {m['cpu_model']}, {m['cpus']} CPUs, load average {m['load_average']:g} at the start and "
              f"{report['load_average_end']:g} at the end; total {report['seconds']:.0f} s", "",
              "targets (largest floor):"]
    lines += [f"- {t['target']}: {t['measured']} ({t['limit']}) {'met' if t['met'] else 'NOT met'}"
              for t in report["targets"]]
    return "\n".join(lines)
