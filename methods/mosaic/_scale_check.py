"""Is the survey's scale right? Ask the registration: a similarity fit of registered offsets to recorded ones.

A survey's ``mm_per_px`` turns its recorded poses into map pixels; the pair
registrations measure where the frames really lie, in pixels of the
pictures. At the right scale the two agree up to the odometry's drift; 10 %
off, every registered offset is 10 % longer (or shorter) than its recorded
one. So the check fits ``registered ≈ k R recorded`` over the offsets
between the frames of every pair the registration placed (scale ``k``, a
rotation ``R``; least squares, Umeyama's fit without the shift, so it does
not matter where each part of the map sits), and the survey suggests
``mm_per_px / k``.

Which pairs: every pair whose registration is a real match (its score
passed the threshold, its peak inside the search), also those rejected for
lying far from their nominal offset — that is what a wrong scale does, and
leaving them out would bias the fit towards the recorded scale. Matches
that agree with no common similarity (a repeated print matched to its
copy) drop out of the fit, which is refitted on the rest; how far an offset
may be off is set by the offsets' own scatter, since recorded poses are
only as good as the robot's. How many pairs
were accepted does not enter: on a floor of repeated prints many are rightly
rejected at the right scale.
"""

from __future__ import annotations

import numpy as np

#: Fewer offsets than this (or none with any length) leave the scale unchecked.
MIN_LINKS = 3
#: An offset agrees with the fit within this many pixels (or three robust sigmas of the offsets'
#: scatter about it, when the recorded poses scatter more) plus :data:`SLACK` of its length.
AGREE_PX = 3.0
#: Share of an offset's length it may be off the fit (the odometry's allowed drift).
SLACK = 0.02


def _umeyama(measured: np.ndarray, recorded: np.ndarray) -> tuple[float, np.ndarray]:
    """Scale and rotation (no reflection) of the least-squares fit ``measured ≈ k R recorded``."""
    u, sigma, vt = np.linalg.svd(measured.T @ recorded)
    d = np.array([1.0, np.sign(np.linalg.det(u @ vt)) or 1.0])
    return float((sigma * d).sum() / np.sum(recorded ** 2)), u @ np.diag(d) @ vt


def similarity_scale(measured, recorded) -> dict:
    """The scale and turn of registered offsets against recorded ones, fitted on the offsets that agree.

    Parameters
    ----------
    measured : array_like, shape (M, 2)
        Registered offsets between pairs of frames (map px).
    recorded : array_like, shape (M, 2)
        The same pairs' offsets from the recorded poses (map px at the survey's ``mm_per_px``).

    Returns
    -------
    dict
        ``offsets`` given and ``links`` fitted; when at least :data:`MIN_LINKS`
        agree: ``ratio`` (registered length over recorded, ``k``), ``turn_deg``
        and ``rms_px`` (what the similarity leaves of the fitted offsets).
    """
    measured = np.asarray(measured, float).reshape(-1, 2)
    recorded = np.asarray(recorded, float).reshape(-1, 2)
    keep = np.isfinite(measured).all(axis=1) & np.isfinite(recorded).all(axis=1) & (np.hypot(*recorded.T) > 0)
    measured, recorded = measured[keep], recorded[keep]
    out = {"offsets": int(len(measured)), "links": 0, "ratio": None}
    if len(measured) < MIN_LINKS:
        return out
    # start from the median length ratio (robust to wrong matches), then refit on the offsets that agree
    ratio = float(np.median(np.sum(measured * recorded, axis=1) / np.sum(recorded ** 2, axis=1)))
    rotation = np.eye(2)
    for _ in range(3):
        left = np.hypot(*(measured - ratio * recorded @ rotation.T).T)
        # as far off as the recorded poses' own scatter (three robust sigmas), or AGREE_PX
        agree = left <= max(AGREE_PX, 3 * 1.4826 * float(np.median(left))) + SLACK * np.hypot(*recorded.T)
        if agree.sum() < MIN_LINKS:
            return out
        ratio, rotation = _umeyama(measured[agree], recorded[agree])
    left = measured[agree] - ratio * recorded[agree] @ rotation.T
    out.update({"links": int(agree.sum()), "ratio": round(ratio, 5),
                "turn_deg": round(float(np.degrees(np.arctan2(rotation[1, 0], rotation[0, 0]))), 4),
                "rms_px": round(float(np.sqrt(np.mean(np.sum(left ** 2, axis=1)))), 3)})
    return out


def scale_check(measured, recorded, mm_per_px: float, *, tolerance_pct: float) -> tuple[dict, str | None]:
    """The scale fit (:func:`similarity_scale`) with the scale the survey suggests, and its one-line warning.

    Returns
    -------
    check : dict
        The fit, ``mm_per_px`` used, ``suggested_mm_per_px`` and ``tolerance_pct``.
    warning : str or None
        Says the scale is off (by how much, the suggested scale) when the
        ratio is farther than ``tolerance_pct`` from 1, or that too few pairs
        were registered to check it; None at the right scale.
    """
    check = similarity_scale(measured, recorded)
    check.update({"mm_per_px": mm_per_px, "tolerance_pct": tolerance_pct, "suggested_mm_per_px": None})
    if check["ratio"] is None:
        return check, (f"only {check['links']} of {check['offsets']} registered pair(s) agree on a scale: the "
                       f"scale cannot be checked; check --mm-per-px (this build used {mm_per_px:g} mm/px) "
                       "or the poses")
    suggested = mm_per_px / check["ratio"]
    check["suggested_mm_per_px"] = round(suggested, 4)
    off_pct = 100.0 * (check["ratio"] - 1.0)
    if abs(off_pct) <= tolerance_pct:
        return check, None
    return check, (f"the registered frames lie {abs(off_pct):.1f} % {'farther apart' if off_pct > 0 else 'closer'} "
                   f"than the recorded poses say at {mm_per_px:g} mm/px (similarity fit over {check['links']} "
                   f"pairs): a wrong scale; the survey suggests --mm-per-px {suggested:.4g}")
