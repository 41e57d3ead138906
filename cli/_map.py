"""``groundmap methods``, ``map build`` and ``locate``: the method commands."""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from .._parallel import one_opencv_thread
from ..datasets._outputs import check_output
from ..errors import UserError
from ..methods import DEFAULT_METHOD, PRESETS, Method, describe, get, names
from ..methods._config import locate_values
from ..methods._tiles import TILE_PX, Tiling
from ._options import (
    SESSION_HELP,
    add_force_option,
    add_json_option,
    add_map_option,
    add_method_option,
    add_out_option,
    add_quiet_option,
    add_radius_px_option,
    add_scheduler_option,
    add_settings_option,
    add_survey_option,
    add_topic_options,
    count,
    finite,
    positive,
)

_TRUE, _FALSE = {"1", "true", "yes", "on"}, {"0", "false", "no", "off"}


def register(subparsers) -> None:
    """Add ``methods``, ``map build`` and ``locate`` to the ``groundmap`` parser."""
    listing = subparsers.add_parser(
        "methods", help="list the localization methods and their options",
        description="List every registered method (built-in and plugins) with a one-line description "
                    "and its config fields with their defaults.")
    add_json_option(listing)
    listing.set_defaults(func=_methods_handler)
    _register_map(subparsers)
    _register_locate(subparsers)


def _register_map(subparsers) -> None:
    """``map build``, ``map convert`` and ``map info``."""
    map_parser = subparsers.add_parser("map", help="build ground maps",
                                       description="Build a ground map from a survey session.")
    map_commands = map_parser.add_subparsers(dest="map_command", metavar="COMMAND", required=True)
    build = map_commands.add_parser(
        "build", help="mosaic a survey into a map file (and a preview picture)",
        description="Mosaic a survey session into a ground map with one method, write it to --out and a "
                    "preview picture beside it (--out with the suffix .png).")
    add_method_option(build, default=DEFAULT_METHOD,
                      help=f"method name, see `groundmap methods` (default: {DEFAULT_METHOD})")
    add_survey_option(build, required=True, help=f"survey session, {SESSION_HELP}")
    add_topic_options(build, scale_help="scale of the survey images (overrides the file's metadata)")
    add_settings_option(build, help="override a config field of the method (repeatable), e.g. "
                                    "--set stop_search_px=24")
    add_out_option(build, help="map file to write, e.g. floor.gmap")
    add_force_option(build, help="overwrite --out and its preview if they exist")
    add_quiet_option(build)
    add_scheduler_option(build, help="register the mosaic's survey pairs on the Dask cluster of this scheduler, "
                                     "e.g. tcp://10.0.0.5:8786 (default: threads of this process; same answers)")
    build.add_argument("--tile-px", type=count, default=TILE_PX, help=f"side of the map's tiles in px (default: {TILE_PX})")
    build.set_defaults(func=_build_handler)

    convert = map_commands.add_parser(
        "convert", help="rewrite a map file in the current format (tiles on disk)",
        description="Read a map file of any format version groundmap reads and write it in the current "
                    "one (version 2: features and gray in zarr tiles, read lazily when large).")
    convert.add_argument("old", type=Path, help="map file to read")
    convert.add_argument("new", type=Path, help="map file to write")
    add_force_option(convert, help="overwrite NEW if it exists")
    convert.set_defaults(func=_convert_handler)


def _register_locate(subparsers) -> None:
    """``locate``."""
    locate = subparsers.add_parser(
        "locate", help="locate images in a map",
        description="Where does each image's centre lie in the map? Prints map pixels, metres in frame 'map' (z up), "
                    "yaw, score, confidence and whether the method claims a place.")
    add_map_option(locate, help="map file from `map build`")
    locate.add_argument("images", nargs="+", type=Path, metavar="IMAGE", help="picture(s) of the floor")
    near = locate.add_mutually_exclusive_group()
    near.add_argument("--near", nargs=2, type=finite, default=None, metavar=("X_M", "Y_M"),
                      help="search only near this place of frame 'map' (metres, z up, as the robot's own guess and "
                           "groundmap track's /groundmap/pose give it); needs --radius-m or --radius-px")
    near.add_argument("--near-px", nargs=2, type=finite, default=None, metavar=("X_PX", "Y_PX"),
                      help="search only near this map-image pixel (frame 'map_px'); needs --radius-px or --radius-m")
    radius = locate.add_mutually_exclusive_group()
    radius.add_argument("--radius-m", type=positive, default=None, help="radius of the search window in metres (> 0)")
    add_radius_px_option(radius, default=None, help="radius of the search window in map pixels (> 0)")
    locate.add_argument("--candidates", type=count, default=1, metavar="K",
                        help="also list the K best distinct places (score, located) to see a floor's copies "
                             "(default: 1, the answer alone)")
    add_settings_option(locate, help="override a locate-time config field of the map's method (repeatable), "
                                     "e.g. --set coarse_levels=0; build-time fields need a rebuilt map")
    add_json_option(locate)
    locate.set_defaults(func=_locate_handler)


# ---------------------------------------------------------------- methods

def _methods_handler(args) -> int:
    listing = []
    for name in names():
        description, defaults = describe(name)
        preset = PRESETS.get(name)
        listing.append({"name": name, "description": description, "config": defaults,
                        "preset": {"base": preset.base, "overrides": preset.overrides} if preset else None})
    if args.json:
        print(json.dumps({"methods": listing, "default": DEFAULT_METHOD}, indent=1, default=list))
        return 0
    for entry in listing:
        mark = "  (default)" if entry["name"] == DEFAULT_METHOD else ""
        print(f"{entry['name']}{mark}\n    {entry['description']}")
        if entry["preset"]:
            changes = ", ".join(f"{k}={v!r}" for k, v in entry["preset"]["overrides"].items())
            print(f"    preset: {entry['preset']['base']} with {changes}")
        fields = ", ".join(f"{k}={v!r}" for k, v in entry["config"].items())
        print(f"    config: {fields or 'none'}")
    return 0


# ---------------------------------------------------------------- map build

def _parse_value(key: str, text: str, default):
    """``text`` as the type of the field's default (bool, int, float, str, or a JSON list for a tuple)."""
    try:
        if isinstance(default, (tuple, list)):
            value = json.loads(text)
            if not isinstance(value, list):
                raise ValueError("expected a JSON list such as [[120, 160], [60, 120]] or [-3, 3]")
            return value
        if isinstance(default, bool):
            if text.lower() in _TRUE | _FALSE:
                return text.lower() in _TRUE
            raise ValueError("expected true or false")
        if isinstance(default, int):
            return int(text)
        if isinstance(default, float):
            value = float(text)
            if not math.isfinite(value):
                raise ValueError("expected a finite number")
            return value
    except ValueError as exc:   # json.JSONDecodeError is a ValueError
        raise UserError(f"--set {key}={text}: {exc}; the default is {default!r}") from None
    return text


def parse_settings(method: str, settings: list[str]) -> dict:
    """``["key=value", ...]`` as config overrides of ``method``, typed like the config's defaults."""
    _, defaults = describe(method)
    overrides = {}
    for item in settings:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise UserError(f"--set {item!r}: write KEY=VALUE, e.g. --set stop_search_px=24")
        if key not in defaults:
            raise UserError(f"--set {key}: method {method!r} has no config field {key!r}; "
                            f"known: {', '.join(defaults) or 'none'}")
        overrides[key] = _parse_value(key, text.strip(), defaults[key])
    return overrides


def _build_handler(args) -> int:
    from ..bench._map_build import build_map_file

    method = get(args.method, **parse_settings(args.method, args.settings))
    built = build_map_file(method, args.survey, args.out, force=args.force, mm_per_px=args.mm_per_px,
                           image_topic=args.image_topic, pose_topic=args.pose_topic,
                           camera_extrinsics=args.camera_extrinsics, max_pose_gap_ms=args.max_pose_gap_ms,
                           scheduler=args.scheduler, tiling=Tiling(tile_px=args.tile_px))
    gmap = built.gmap
    placed = int((~np.isnan(gmap.placements[:, 0])).sum())
    report = gmap.meta.get("mosaic", {})
    print(f"built {method.name} map of {gmap.shape[1]}×{gmap.shape[0]} px (width × height) "
          f"from {placed}/{built.survey_frames} frames in {built.seconds:.1f} s")
    consistency = report.get("consistency")
    if consistency:
        line = (f"mosaic consistency: {consistency['accepted']}/{consistency['pairs']} pairs accepted, "
                f"residual RMS {consistency['rms_residual_px']} px; placements vs recorded poses "
                f"RMS {consistency['vs_survey_poses']['rms_px']} px")
        if "vs_true_poses" in consistency:
            line += f", vs true poses RMS {consistency['vs_true_poses']['rms_px']} px"
        print(line)
    thresholds = gmap.meta.get("located_thresholds")
    if thresholds:
        rate = next(iter(thresholds.values()))["rate"]
        print(f"located thresholds at {rate:.0%} false locations ({gmap.meta['calibrate_s']:.1f} s): "
              + ", ".join(f"{size} {t['threshold']:.4f} ({t['samples']} null samples)"
                          for size, t in thresholds.items()))
    options = method.config_dict()
    if options.get("robust") and options.get("located_rule") == "null":
        print("located: the best peak of every search must stand out from the same search with the query "
              f"turned by 180° ({options['false_location_rate']:.0%} false locations); nothing to calibrate")
    for warning in report.get("warnings", []):
        print(f"warning: {warning}", file=sys.stderr)
    if report.get("at_edge"):
        print(f"warning: {report['at_edge']} pair match(es) hit the edge of the search; "
              "consider --set stop_search_px=... / column_search_px=...", file=sys.stderr)
    print(f"map: {args.out}\npreview: {built.preview}")
    return 0


def _convert_handler(args) -> int:
    from ..methods._map import FORMAT_VERSION, GroundMap

    check_output(args.new, force=args.force, inputs=[args.old], option="NEW", example="floor.gmap")
    GroundMap.load(args.old, lazy_bytes=float("inf")).save(args.new)
    print(f"map: {args.new} (format version {FORMAT_VERSION})")
    return 0


# ---------------------------------------------------------------- locate

def read_image(path: Path) -> np.ndarray:
    """A picture file as uint8 gray or BGR (alpha dropped)."""
    if not path.is_file():
        raise UserError(f"{path}: no such image file")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise UserError(f"{path}: not a picture OpenCV can read (PNG, JPEG, ...)")
    if image.ndim == 3 and image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    return image


def _floor(gmap, x_px: float, y_px: float):
    """A map pixel's place in frame ``map`` (metres, z up: the image floor's (x, -y)), or None without floor poses."""
    from ..datasets._frames import floor_to_map
    from ..datasets._session import Pose

    try:
        place = floor_to_map(Pose(*gmap.to_floor(x_px, y_px)))
    except UserError:
        return None
    return place.x_m, place.y_m


def _window(args, gmap) -> tuple[tuple[float, float] | None, float | None]:
    """The search window (map pixels) of ``--near``/``--near-px`` and ``--radius-m``/``--radius-px``."""
    from ..datasets._frames import map_to_pixel, metres_per_pixel

    where, radius = args.near or args.near_px, args.radius_m or args.radius_px
    if (where is None) != (radius is None):
        raise UserError("--near (or --near-px) and --radius-m (or --radius-px) go together; give both or neither")
    if where is None:
        return None, None
    m = gmap.floor_transform() if (args.near or args.radius_m) else None
    near = map_to_pixel(m, *args.near) if args.near else tuple(args.near_px)
    return near, (args.radius_m / metres_per_pixel(m) if args.radius_m else args.radius_px)


def _locate_handler(args) -> int:
    method, gmap = Method.from_map(args.map_file)
    near, radius_px = _window(args, gmap)
    if args.settings:
        overrides = parse_settings(gmap.method, args.settings)
        building = sorted(set(overrides) - set(locate_values(method.config)))
        if building:
            raise UserError(f"--set {building[0]}: a build-time option of {gmap.method} (the map depends on it); "
                            f"rebuild the map with `groundmap map build --set {building[0]}=...`")
        method = get(gmap.method, **{**gmap.config, **overrides})
    results = [_locate_one(method, gmap, path, args, near, radius_px) for path in args.images]
    failed = [r for r in results if "error" in r]
    if args.json:
        print(json.dumps({"map": str(args.map_file), "method": gmap.method, "results": results}, indent=1))
        return 2 if failed else 0
    for r in results:
        if "error" in r:   # one line on stderr; the other pictures are still answered
            print(f"groundmap: error: {r['error']}", file=sys.stderr)
            continue
        print(_answer_line(r))
        for k, c in enumerate(r["candidates"], 1):
            print(f"  candidate {k}: x_px={c['x_px']:.2f} y_px={c['y_px']:.2f} yaw_deg={math.degrees(c['yaw']):.2f} "
                  f"score={c['score']:.4f}" + (" stands out" if c["located"] else ""))
    return 2 if failed else 0


def _locate_one(method, gmap, path: Path, args, near, radius_px) -> dict:
    """One picture's answer as a dict (searched within ``near``/``radius_px``, map pixels, when given), or
    ``{"image", "error"}`` when the picture cannot be searched."""
    try:
        image = searchable_image(path, gmap)
    except UserError as exc:
        return {"image": str(path), "error": " ".join(str(exc).split())}
    start = time.perf_counter()
    with one_opencv_thread():
        est = method.locate(gmap, image, near=near, radius_px=radius_px, candidates=args.candidates)
    seconds = time.perf_counter() - start
    floor = _floor(gmap, est.x_px, est.y_px) if est.score > 0 else None   # a score 0 answer has no place
    return {"image": str(path), **est.to_dict(), "x_m": floor[0] if floor else None,
            "y_m": floor[1] if floor else None, "seconds": round(seconds, 4)}


#: The smallest picture side a search can place (a few feature cells).
MIN_QUERY_SIDE_PX = 16


def searchable_image(path: Path, gmap) -> np.ndarray:
    """The picture at ``path`` when a search can place it in ``gmap``: not tiny, not larger than the map,
    not one flat grey; else a UserError saying what is wrong with it."""
    image = read_image(path)
    height, width = image.shape[:2]
    frame_h, frame_w = gmap.frame_size
    if min(height, width) < MIN_QUERY_SIDE_PX:
        raise UserError(f"{path}: is {width}×{height} px, too small to search (at least {MIN_QUERY_SIDE_PX} px a "
                        f"side; the map's frames are {frame_w}×{frame_h} px)")
    if height > gmap.shape[0] or width > gmap.shape[1]:
        raise UserError(f"{path}: is {width}×{height} px, larger than the map ({gmap.shape[1]}×{gmap.shape[0]} px); "
                        f"give a picture of the floor at the map's scale (its frames are {frame_w}×{frame_h} px)")
    if float(image.max()) - float(image.min()) < 2:
        raise UserError(f"{path}: is one flat grey value ({int(image.min())}), no texture to match; check the "
                        "camera's exposure, light and lens cap")
    return image


def _answer_line(r: dict) -> str:
    """One answer in text: the best place (also when not located), the verdict and why."""
    where = f"x_m={r['x_m']:.4f} y_m={r['y_m']:.4f} " if r["x_m"] is not None else ""
    return (f"{r['image']}: {r['verdict'].replace('_', ' ')} ({r['reason']}); best place x_px={r['x_px']:.2f} "
            f"y_px={r['y_px']:.2f} {where}yaw_deg={math.degrees(r['yaw']):.2f} score={r['score']:.4f} "
            f"confidence={r['confidence']:.3f} chance={r['chance']:.2g} located={'yes' if r['located'] else 'no'}")
