"""The locate child of ``groundmap speed --large``: a user's program locating crops on a map file.

Run as ``python -m groundmap.bench.speed._large_locate MAP CROPS METHOD``; prints
one JSON object. The map is read as a user's program reads it (a large map
lazily, in tiles); the crops, their map-relative truth and tracking priors
come from :func:`prepare_crops` (an ``.npz`` file), so this process holds
no session. Every crop is located three ways, each in its own loop: over
the whole map as cut (at the map's heading, up to the queries' own turn of
a degree or so), over the whole map turned by a seeded heading (any
heading), and in the tracking window around the true place moved by a few
pixels. An answer is right when located within the tolerance of the truth,
false when located elsewhere; its search is right when its best place is
within the tolerance, whatever the verdict. On a map read in tiles the
tracking locates are run once more with the tile cache emptied before each,
counting the feature tiles each reads from the file.
"""

from __future__ import annotations

import json
import resource
import sys
import time

import cv2
import numpy as np

#: The tracking prior is the true place moved by a whole number of px up to this, per axis.
PRIOR_JITTER_PX = 3
#: Half-size of the tracking window (the one ``groundmap speed`` times).
TRACKING_RADIUS_PX = 10.0


def turned_crop(frame: np.ndarray, shape: tuple[int, int], degrees: float) -> np.ndarray:
    """The ``shape`` crop at the centre of ``frame`` turned by ``degrees`` about it (its centre stays the
    frame's, so the truth of the centred crop holds); the frame must hold the turned crop."""
    h, w = frame.shape[:2]
    m = cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), degrees, 1.0)
    turned = cv2.warpAffine(frame, m, (w, h), flags=cv2.INTER_LINEAR)
    ch, cw = shape
    y0, x0 = (h - ch) // 2, (w - cw) // 2
    return turned[y0:y0 + ch, x0:x0 + cw]


def prepare_crops(survey_path, queries_path, map_path, repeat: int, shape: tuple[int, int], tolerance_mm: float,
                  out, *, seed: int = 0) -> None:
    """Centred and turned crops of ``repeat`` queries spread over them, their map-relative truth and
    tracking priors (``.npz``)."""
    from ...datasets import read_session
    from ...methods._map import GroundMap
    from .._crops import centred_crop
    from .._truth import cut_centres_floor, map_relative_truth, survey_true_poses
    from ._crops import sample_indices

    survey_poses, _ = survey_true_poses(read_session(survey_path))
    queries = read_session(queries_path)
    gmap = GroundMap.load(map_path)
    indices = sample_indices(len(queries), repeat)
    frame_shape = queries.frames[0].image.shape[:2]
    cut = centred_crop(*shape, frame_shape)
    centres = cut_centres_floor(queries.poses_array(), cut.centre_offset(frame_shape), queries.mm_per_px)
    truth = map_relative_truth(centres, survey_poses, gmap.placements, gmap.frame_size, gmap.mm_per_px)[indices]
    rng = np.random.default_rng(seed)
    headings = rng.uniform(-180.0, 180.0, len(indices))
    np.savez(out, crops=np.stack([cut.apply(queries.frames[i].image) for i in indices]),
             turned=np.stack([turned_crop(queries.frames[i].image, shape, a) for i, a in zip(indices, headings)]),
             truth=truth, priors=truth + rng.integers(-PRIOR_JITTER_PX, PRIOR_JITTER_PX + 1, truth.shape),
             tolerance_px=tolerance_mm / gmap.mm_per_px)


def _judged(answers: list, truth: np.ndarray, tolerance_px: float, ms: list[float]) -> dict:
    """Median ms; shares whose best place is within tolerance (``search_right``, whatever the verdict) and
    that are located there (``right``); count located elsewhere (``false``)."""
    located = np.array([a.located for a in answers])
    near = np.hypot(*(np.array([(a.x_px, a.y_px) for a in answers], float) - truth).T) <= tolerance_px
    return {"ms": round(float(np.median(ms)), 3), "search_right": round(float(near.mean()), 3),
            "right": round(float((located & near).mean()), 3), "false": int((located & ~near).sum())}


def cold_tile_reads(method, gmap, crops, priors) -> float:
    """Median feature tiles a tracking locate reads from the file with the tile cache emptied first
    (untimed): the tiles under its window, out of the map's."""
    reads = []
    for crop, prior in zip(crops, priors):
        gmap.features.cache.clear()
        before = gmap.features.cache.reads
        method.locate(gmap, crop, near=tuple(prior), radius_px=TRACKING_RADIUS_PX)
        reads.append(gmap.features.cache.reads - before)
    return float(np.median(reads))


def locate_child(map_path: str, crops_path: str, method_name: str) -> dict:
    """Times and judgements of the global, any-heading and tracking locates (see the module docstring)."""
    from ... import methods
    from ..._parallel import one_opencv_thread
    from ...methods._map import GroundMap

    data = np.load(crops_path)
    truth, priors, tolerance = data["truth"], data["priors"], float(data["tolerance_px"])
    method = methods.get(method_name)
    start = time.perf_counter()
    gmap = GroundMap.load(map_path)
    report = {"load_s": round(time.perf_counter() - start, 2)}

    def each(call, images):
        answers, ms = [], []
        for k, image in enumerate(images):
            begin = time.perf_counter()
            answers.append(call(k, image))
            ms.append((time.perf_counter() - begin) * 1e3)
        return _judged(answers, truth, tolerance, ms)

    with one_opencv_thread():
        begin = time.perf_counter()
        method.locate(gmap, data["crops"][0])      # builds the per-map caches (the place index)
        report["first_global_s"] = round(time.perf_counter() - begin, 2)
        report["global"] = each(lambda k, image: method.locate(gmap, image), data["crops"])
        report["any_heading"] = each(lambda k, image: method.locate(gmap, image), data["turned"])
        report["tracking"] = each(lambda k, image: method.locate(gmap, image, near=tuple(priors[k]),
                                                                 radius_px=TRACKING_RADIUS_PX), data["crops"])
        if gmap.is_tiled():
            report["tracking"]["tile_reads"] = cold_tile_reads(method, gmap, data["crops"], priors)
    report.update({"queries": len(truth), "tiled": gmap.is_tiled(), "map_px": list(gmap.shape),
                   "index_keypoints": int(len(gmap.extras.get("place_xy", ()))),
                   "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)})
    return report


if __name__ == "__main__":
    print(json.dumps(locate_child(*sys.argv[1:4])))
