"""The off-map query set is off the map: the bench refuses one it would score as false locations."""

from __future__ import annotations

from pathlib import Path

from ..errors import UserError


def check_offmap_set(offmap: Path, surveys: list[Path], *, mm_per_px: float | None = None) -> None:
    """Refuse an ``--offmap`` session that is not off the map: it would be scored as false locations.

    A session that says it is on-map (a survey, or queries whose metadata
    says ``offmap`` false) is refused; so is one whose recorded poses lie
    mostly among the survey's frame centres.

    Parameters
    ----------
    offmap : Path
        The off-map query session.
    surveys : list of Path
        The surveys of the run's datasets.
    mm_per_px : float, optional
        The scale of sessions that do not record it.

    Raises
    ------
    UserError
        The session is on the map, in one line naming it.
    """
    import numpy as np

    from ..datasets import read_session

    session = read_session(offmap, mm_per_px=mm_per_px)
    if session.role == "survey" or session.meta.get("offmap") is False:
        what = "a survey" if session.role == "survey" else "on-map queries (metadata offmap false)"
        raise UserError(f"--offmap {offmap}: is {what}; give queries of floor the survey did not see, "
                        "or leave --offmap out")
    poses = session.poses_array()[:, :2]
    poses = poses[~np.isnan(poses).any(axis=1)]
    for survey in surveys:
        centres = read_session(survey, mm_per_px=mm_per_px).poses_array()[:, :2]
        centres = centres[~np.isnan(centres).any(axis=1)]
        if not len(poses) or not len(centres):
            continue
        inside = ((poses >= centres.min(axis=0)) & (poses <= centres.max(axis=0))).all(axis=1)
        if inside.mean() > 0.5:
            raise UserError(f"--offmap {offmap}: {int(inside.sum())} of its {len(poses)} queries lie among the "
                            f"survey {survey}'s frames, so they are on the map; give off-map queries")
