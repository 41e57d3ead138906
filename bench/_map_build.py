"""A map file from a survey file: what ``groundmap map build`` does, for the command and the tracking table.

The survey is read (scale, topics and mount as given), refused when it is not
a survey, mosaicked by the method, and the map saved with its preview picture
beside it (``--out`` with the suffix ``.png``), both or neither.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from ..methods._tiles import Tiling


@dataclass(frozen=True)
class BuiltMap:
    """A finished build: the map, the frames it was built from, the build's seconds and the two files."""

    gmap: object
    survey_frames: int
    seconds: float
    out: Path
    preview: Path


def preview_path(map_path: Path) -> Path:
    """Where a map build puts the preview picture of ``map_path``."""
    preview = map_path.with_suffix(".png")
    return preview if preview != map_path else map_path.with_name(map_path.name + ".png")


def build_map_file(method, survey, out, *, force: bool = False, mm_per_px: float | None = None,
                   image_topic: str | None = None, pose_topic: str | None = None, camera_extrinsics=None,
                   max_pose_gap_ms: float | None = None, scheduler: str | None = None,
                   tiling: Tiling = Tiling()) -> BuiltMap:
    """Mosaic the survey session at ``survey`` with ``method`` and save the map to ``out`` and its preview.

    Parameters
    ----------
    method : Method
        A configured method (:func:`methods.get`).
    survey : path-like
        The survey session (``.mcap`` or rosbag2 folder).
    out : path-like
        The map file; the preview goes to :func:`preview_path` of it.
    force : bool
        Overwrite an existing map and preview (never an input).
    mm_per_px, image_topic, pose_topic, camera_extrinsics, max_pose_gap_ms
        How to read the survey, as :func:`datasets.read_session` takes them.
    scheduler : str, optional
        A Dask scheduler's address to register the survey's pairs on (default: threads of this process;
        the same answers).
    tiling : Tiling
        How the map is tiled (``map build --tile-px``; the same map either way).

    Returns
    -------
    BuiltMap
    """
    from ..datasets import read_session
    from ..datasets._atomic import output_set
    from ..datasets._outputs import check_output
    from ..datasets._session import check_survey
    from ..errors import plain_warnings
    from ..methods.mosaic._preview import save_preview

    survey, out = Path(survey), Path(out)
    check_output(out, force=force, inputs=[survey], example="floor.gmap")
    check_output(preview_path(out), force=force, inputs=[survey], label="preview")
    with plain_warnings():
        session = read_session(survey, mm_per_px=mm_per_px, image_topic=image_topic, pose_topic=pose_topic,
                               camera_extrinsics=camera_extrinsics, max_pose_gap_ms=max_pose_gap_ms)
    check_survey(session, str(survey))
    start = time.perf_counter()
    gmap = method.build_map(session, **_build_options(method, tiling=tiling, scheduler=scheduler))
    seconds = time.perf_counter() - start
    with output_set():   # the map and its preview, both from this run or neither
        gmap.save(out)
        preview = save_preview(gmap, preview_path(out))
    return BuiltMap(gmap, len(session), seconds, out, preview)


def _build_options(method, *, tiling: Tiling, scheduler: str | None) -> dict:
    """The build options the user set, for ``method.build_map``.

    The method contract is ``build_map(survey)``: a plugin written to it still builds
    when neither ``--tile-px`` nor ``--scheduler`` is given; one that cannot take an
    option the user set is refused with one line rather than a traceback.
    """
    import inspect

    from ..errors import UserError

    options = {name: value for name, value, default in (("tiling", tiling, Tiling()), ("scheduler", scheduler, None))
               if value != default}
    parameters = inspect.signature(method.build_map).parameters.values()
    takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters)
    refused = [name for name in options if not takes_any and name not in {p.name for p in parameters}]
    if refused:
        flags = {"tiling": "--tile-px", "scheduler": "--scheduler"}
        raise UserError(f"method {method.name!r} builds its map without {' or '.join(flags[n] for n in refused)}; "
                        "leave the option out for this method")
    return options

