"""``groundmap speed``: the speed of map building, locating and tracking, measured (``groundmap track``
is :mod:`cli._track`)."""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..errors import UserError
from ._options import (
    SESSION_HELP,
    add_json_option,
    add_methods_and_crops_options,
    add_queries_option,
    add_quiet_option,
    add_survey_option,
    count,
    names,
)


def register(subparsers) -> None:
    """Add the ``speed`` sub-command."""
    from ..bench.speed._crops import PRIOR_JITTER_PX, TRACKING_RADIUS_PX
    from ..bench.speed._measure import DEFAULT_REPEAT

    s = subparsers.add_parser(
        "speed", help="time map building, global and tracking locates against cv2.matchTemplate",
        description="For each method and crop: median ms per whole-map locate and per tracking locate "
                    f"(window of ±{TRACKING_RADIUS_PX:g} px, the tracker's for a prediction {PRIOR_JITTER_PX} px "
                    "off, around the true place moved by up to that), map build seconds, and in the same "
                    "run, on the same map and crops, cv2.matchTemplate(TM_CCORR_NORMED) of the gray crop on "
                    "the gray map as the baseline, with the ratio method/baseline and how often each answer "
                    "is correct (and, for the first method, the same as its exhaustive search); then the "
                    "frames/s of `groundmap track` with the first method over the queries replayed as a "
                    "serpentine path; peak memory (ru_maxrss, worker processes included); the machine "
                    "(CPU model, cores, load); and "
                    "the speed targets read against it. See docs/performance.md.")
    add_survey_option(s, help=f"survey session, {SESSION_HELP} (default: the bench's data/default/, "
                                           "recorded when missing)")
    add_queries_option(s, help="query session with true poses (default: queries.mcap beside --survey)")
    add_methods_and_crops_options(
        s, methods_help="comma-separated methods (default: the default method, then all others)",
        crops_help="comma-separated HxW crops (default: the bench matrix's, 200x300,120x160,60x120)")
    s.add_argument("--repeat", type=count, default=DEFAULT_REPEAT,
                   help=f"query crops timed per method and crop; medians are reported (default: {DEFAULT_REPEAT})")
    s.add_argument("--no-track", action="store_true", help="skip the tracking-throughput run")
    s.add_argument("--large", action="store_true",
                   help="instead: the default floor and square floors of --large-sides (recorded into "
                        "--large-dir the first time), each built and located in child processes: build time "
                        "and peak memory, locate peak memory, global (map heading and any heading) and "
                        "tracking locate times, right and false answers, and the targets (first method of "
                        "--methods, default the default method), e.g. groundmap speed --large --repeat 40")
    s.add_argument("--large-dir", type=Path, default=None, metavar="DIR",
                   help="folder of the large floors' sessions (default: data/large)")
    s.add_argument("--large-sides", type=names, default=None, metavar="M,M",
                   help="sides (m) of the square floors measured with --large (default: 5,10: 25 and 100 m²)")
    s.add_argument("--no-builds", action="store_true",
                   help="skip timing the first method's map build through `groundmap map build` and a plain script")
    add_json_option(s, help="print the report as one JSON object")
    add_quiet_option(s)
    s.set_defaults(func=speed_command)


# ---------------------------------------------------------------- speed

def speed_command(args) -> int:
    from ..bench._matrix import load_matrix
    from ..bench.speed._measure import default_dataset_paths, default_methods, measure_speed

    if args.queries is not None and args.survey is None:
        raise UserError("--queries needs --survey (the map is built from the survey)")
    _check_before_recording(args)
    if args.survey is None:
        survey, queries = default_dataset_paths(progress=not args.quiet)
    else:
        survey = args.survey
        queries = args.queries or survey.parent / "queries.mcap"
        if not Path(queries).exists():
            raise UserError(f"{queries}: no query session; give --queries (a session with true poses)")
    if args.large:
        from ..bench.speed._large import DEFAULT_SIDES, LARGE_DIR, format_large, measure_large
        from ..methods import DEFAULT_METHOD

        sides = DEFAULT_SIDES if args.large_sides is None else tuple(_side(v) for v in args.large_sides)
        report = measure_large((Path(survey), Path(queries)), args.large_dir or LARGE_DIR,
                               method=(args.methods or [DEFAULT_METHOD])[0], repeat=args.repeat, sides=sides,
                               progress=not args.quiet)
        print(json.dumps(report, indent=1) if args.json else format_large(report))
        return 0
    matrix = load_matrix()
    report = measure_speed(survey, queries, method_names=args.methods or default_methods(),
                           crops=args.crops or list(matrix.crops), repeat=args.repeat,
                           tolerance_mm=matrix.tolerance_mm, track=not args.no_track,
                           builds=not args.no_builds, progress=not args.quiet)
    print(json.dumps(report, indent=1) if args.json else format_speed(report))
    return 0


def _check_before_recording(args) -> None:
    """Methods, crops and sides refused before the default dataset is recorded (minutes) for them."""
    from .. import methods
    from ..bench._crops import parse_crop

    for name in args.methods or []:
        methods.get(name)
    for crop in args.crops or []:
        parse_crop(crop)
    for value in args.large_sides or []:
        _side(value)


def _side(value: str) -> float:
    try:
        side = float(value)
    except ValueError:
        side = math.nan
    if not (math.isfinite(side) and side > 0):
        raise UserError(f"--large-sides {value}: need positive sides in metres, e.g. 5,10")
    return side


def format_speed(report: dict) -> str:
    """The speed report as a markdown table and a few lines, the targets last."""
    from ..bench._machine import MEMORY_SAMPLE_S
    from ._track import format_track

    head = ("| method | crop | map build s | global ms | first global ms | tracking ms | cv2 ms | "
            "global / cv2 | correct: global | tracking | cv2 | = exhaustive |")
    lines = [head, "|" + " --- |" * (head.count("|") - 1)]
    for r in report["results"]:
        agreement = "-" if r["exhaustive_agreement"] is None else f"{r['exhaustive_agreement']:.2f}"
        lines.append(f"| {r['method']} | {r['crop']} | {r['map_build_s']:.2f} | {r['global_ms']:.2f} | "
                     f"{r['first_global_ms']:.1f} | {r['tracking_ms']:.2f} | {r['baseline_ms']:.2f} | "
                     f"{r['ratio']:.3f} | {r['global_correct']:.2f} | {r['tracking_correct']:.2f} | "
                     f"{r['baseline_correct']:.2f} | {agreement} |")
    m = report["machine"]
    lines += ["", f"{report['repeat']} query crops per row (medians); tracking window ±{report['tracking_radius_px']:g} px; "
                  f"correct = within {report['tolerance_mm']:g} mm of the map-relative truth; "
                  "= exhaustive: share of global answers where the exhaustive search puts them",
              f"machine: {m['cpu_model']}, {m['cpus']} CPUs ({m['usable_cpus']} usable), load average "
              f"{m['load_average']:g} at the start and {report['load_average_end']:g} at the end; "
              f"{m['platform']}, Python {m['python']}, NumPy {m['numpy']}, SciPy {m['scipy']}, OpenCV {m['opencv']}"]
    if report["track"]:
        tr = report["track"]
        lines += ["", f"track ({tr['method']}, queries replayed as a serpentine path, tracking window up to "
                      f"±{tr['radius_px']:g} px, wide window ±{tr['wide_radius_px']:g} px):", format_track(tr)]
        if tr.get("one_process") is not None:
            lines.append(f"in one process: {tr['one_process']['fps']:.1f} frames/s; the search workers "
                         f"started in {tr['workers_start_s']:.1f} s (before the timed run)")
    builds = [f"{r['method']} {r['map_build_s']:.1f} s, of which {r['calibrate_s']:.1f} s located thresholds"
              for r in {r["method"]: r for r in report["results"]}.values() if r.get("calibrate_s") is not None]
    if builds:
        lines += ["", "map builds with located thresholds: " + "; ".join(builds)]
    if report.get("builds"):
        b = report["builds"]
        lines += ["", f"{b['method']} map build in a fresh process: {b['cli_s']:.1f} s through `groundmap map build`, "
                      f"{b['library_s']:.1f} s through a plain script"]
    lines += ["", f"peak memory: {report['peak_rss_mb']:.0f} MB in this process (ru_maxrss), "
                  f"{report['peak_total_mb']:.0f} MB with its worker processes (resident memory summed every "
                  f"{MEMORY_SAMPLE_S * 1000:g} ms); total {report['seconds']:.0f} s"]
    if report["targets"]:
        lines += ["", "targets:"]
        lines += [f"- {t['target']}: {t['measured']} (target {t['limit']}): {'met' if t['met'] else 'NOT met'}"
                  for t in report["targets"]]
    return "\n".join(lines)
