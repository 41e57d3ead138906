"""Small rotations and scale changes between a query and the map (thesis Section 5.2.2).

The thesis's matching assumes the query is taken with the survey's axes and
scale; a robot that drifts off its line turns by a degree or two, and a
tilted camera changes the scale by a few percent. Two tools handle that:

- the orientation tensor turns with the image: if a query is turned by θ
  relative to the map, its ``arg I20`` (twice the local gradient direction)
  is the map's minus 2θ at corresponding pixels, so
  ``θ = ½·arg Σ I20_map · conj(I20_query)`` over a matching window — one
  complex sum, no search (:func:`estimate_yaw`), repeated on the turned-back
  query until it settles (:func:`refine_yaw`);
- for any feature, a small search over yaws (and scales) of a score such as
  the Schwartz score, refined to sub-step by a parabola
  (:func:`rotation_search`).

:func:`warp_view` turns and scales a picture about its centre the way a
camera at the same place would see the floor, so searching with
``warp_view(query, -yaw, 1 / scale)`` brings the query back to map axes.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import Callable, Sequence

import cv2
import numpy as np

from groundmap.datasets.errors import UserError

from groundmap.methods.core.features import orientation_tensor
from groundmap.methods.core.scores import Peak, find_peak


def warp_view(image: np.ndarray, yaw: float, scale: float = 1.0, *,
              interpolation: int = cv2.INTER_LANCZOS4) -> np.ndarray:
    """What a camera at the same centre sees when turned by ``yaw`` and ``scale`` times farther.

    Pixel ``q`` of the output shows the point ``c + scale·R(yaw)·(q − c)`` of
    the input (``c`` the image centre, x = column, y = row, angles from +x
    towards +y as everywhere in groundmap). Borders are reflected. Lanczos
    interpolation: bilinear blurs by an amount that varies with the sub-pixel
    phase, anisotropically, which turned the orientation of a weakly oriented
    floor by up to 0.25° in our tests.

    Parameters
    ----------
    image : ndarray
        Real H×W (or H×W×C) picture.
    yaw : float
        Rotation in radians.
    scale : float
        Floor size of an output pixel relative to an input pixel (> 0);
        above 1 the content appears smaller.
    interpolation : int
        OpenCV interpolation flag; bicubic is 4× cheaper and good enough
        where only a match score is wanted (:func:`locate_robust`).

    Returns
    -------
    ndarray
        Same shape and dtype as ``image``.
    """
    if not (np.isfinite(scale) and scale > 0):
        raise UserError(f"warp_view: scale={scale}; need a positive finite factor")
    if np.iscomplexobj(image):
        raise UserError("warp_view: turn the gray picture, then compute complex features from it")
    h, w = image.shape[:2]
    c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    cos, sin = np.cos(yaw) * scale, np.sin(yaw) * scale
    lin = np.array([[cos, -sin], [sin, cos]])
    m = np.hstack([lin, (c - lin @ c)[:, None]])
    return cv2.warpAffine(image, m, (w, h), flags=interpolation | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_REFLECT_101)


def rotate_image(image: np.ndarray, angle_rad: float) -> np.ndarray:
    """:func:`warp_view` with a turn only: the view of a camera turned by ``angle_rad``."""
    return warp_view(image, angle_rad, 1.0)


def scale_image(image: np.ndarray, factor: float) -> np.ndarray:
    """:func:`warp_view` with a scale only: each output pixel covers ``factor`` input pixels."""
    return warp_view(image, 0.0, factor)


def dominant_orientation(i20: np.ndarray, weights: np.ndarray | None = None) -> tuple[float, float]:
    """Dominant gradient direction of an image and how strongly it dominates.

    Parameters
    ----------
    i20 : ndarray of complex
        Orientation tensor (see :func:`methods.core.features.orientation_tensor`).
    weights : ndarray, optional
        Per-pixel weights (e.g. a centre-weighted window).

    Returns
    -------
    angle : float
        ``½·arg Σ I20`` in (−π/2, π/2].
    coherence : float
        ``|Σ I20| / Σ |I20|`` in [0, 1]: 1 when every neighbourhood has the
        same orientation, near 0 for isotropic texture (then the angle says
        nothing).
    """
    z = np.asarray(i20, np.complex128)
    w = 1.0 if weights is None else np.asarray(weights, float)
    total = complex((z * w).sum())
    mass = float((np.abs(z) * w).sum())
    return 0.5 * float(np.angle(total)), (abs(total) / mass if mass > 0 else 0.0)


def estimate_yaw(query_i20: np.ndarray, reference_i20: np.ndarray, *,
                 weights: np.ndarray | None = None) -> float:
    """Yaw of a query relative to the map window it shows, from the orientation tensors.

    Every pixel votes with the orientation difference between map and query,
    ``I20_ref · conj(I20_query)`` (angle 2θ, weight |I20_ref|·|I20_query|):
    strongly oriented, agreeing neighbourhoods dominate. This needs the map
    window at the query's place (a coarse position, e.g. from an unrotated
    search); pixels far from the centre are displaced by the turn, so a
    window that falls off towards the border (``weights``) helps on fine
    texture.

    Parameters
    ----------
    query_i20, reference_i20 : ndarray of complex, same shape
        Orientation tensors of the query and of the map window centred on it.
    weights : ndarray, optional
        Per-pixel weights of the same shape.

    Returns
    -------
    float
        Yaw θ in radians, in (−π/2, π/2]: the query is the map window seen by
        a camera turned by θ (:func:`rotate_image`).
    """
    q = np.asarray(query_i20)
    r = np.asarray(reference_i20)
    if q.shape != r.shape:
        raise UserError(f"estimate_yaw: query I20 {q.shape} and map window {r.shape} differ; "
                        "cut the map window at the query's size")
    votes = r.astype(np.complex128) * np.conj(q.astype(np.complex128))
    if weights is not None:
        votes = votes * np.asarray(weights, float)
    return 0.5 * float(np.angle(votes.sum()))


def refine_yaw(query_gray: np.ndarray, reference_gray: np.ndarray, *, initial: float = 0.0,
               iterations: int = 4, tol: float = np.radians(0.01), sigma1: float = 1.0,
               sigma2: float = 2.5) -> float:
    """Yaw of a gray query relative to its map window, by repeated :func:`estimate_yaw`.

    A single estimate compares pixels the turn has displaced by up to
    ``θ·r`` (10 px at 3° in a 240×320 frame), which blurs the votes on
    weakly oriented floors. Turning the query back by the current estimate
    and estimating what is left converges in a few steps.

    Parameters
    ----------
    query_gray, reference_gray : ndarray
        The query and the map's gray window at the query's place, same shape.
    initial : float
        Starting yaw (radians).
    iterations : int
        Most refinement steps.
    tol : float
        Stop when a step changes the yaw by less than this (radians).
    sigma1, sigma2 : float
        Orientation-tensor scales (see :func:`methods.core.features.orientation_tensor`).

    Returns
    -------
    float
        Yaw in radians (see :func:`estimate_yaw`).
    """
    ref20, _ = orientation_tensor(reference_gray, sigma1=sigma1, sigma2=sigma2)
    weights = centre_weights(ref20.shape)
    yaw = float(initial)
    for _ in range(iterations):
        back = warp_view(np.asarray(query_gray, np.float32), -yaw)
        step = estimate_yaw(orientation_tensor(back, sigma1=sigma1, sigma2=sigma2)[0], ref20,
                            weights=weights)
        yaw += step
        if abs(step) < tol:
            break
    return yaw


def centre_weights(shape: tuple[int, int]) -> np.ndarray:
    """Separable Hann window: weight 1 at the centre falling to 0 at the border."""
    return np.outer(np.hanning(shape[0] + 2)[1:-1], np.hanning(shape[1] + 2)[1:-1])


def _parabola_vertex(values: Sequence[float], k: int) -> float:
    """Sub-step offset of the maximum at index ``k`` from its two neighbours (0 at the ends)."""
    if k == 0 or k == len(values) - 1:
        return 0.0
    lo, mid, hi = values[k - 1], values[k], values[k + 1]
    curvature = lo - 2.0 * mid + hi
    return float(np.clip(0.5 * (lo - hi) / curvature, -0.5, 0.5)) if curvature < 0 else 0.0


@dataclass(frozen=True)
class RotationSearch:
    """Best yaw and scale of a grid search.

    Attributes
    ----------
    yaw, scale : float
        Refined best yaw (radians) and scale.
    score : float
        Score at the best grid point.
    scores : ndarray, shape (len(angles), len(scales))
        Every evaluated score.
    """

    yaw: float
    scale: float
    score: float
    scores: np.ndarray


def rotation_search(score_fn: Callable[[float, float], float], angles: Sequence[float], *,
                    scales: Sequence[float] = (1.0,)) -> RotationSearch:
    """Evaluate a score over a grid of yaws (and scales) and refine the best by parabolas.

    Parameters
    ----------
    score_fn : callable ``(yaw, scale) -> float``
        Higher is better, e.g. the best Schwartz score of the query turned
        back by ``yaw`` and scaled by ``1 / scale`` near its coarse place.
    angles : sequence of float
        Evenly spaced yaws in radians, increasing (e.g. −3°…3° in 0.5°).
    scales : sequence of float, optional
        Evenly spaced scales, increasing (e.g. 0.97, 0.985, 1, 1.015, 1.03).

    Returns
    -------
    RotationSearch
        Refinement along each axis uses the best point's two neighbours,
        so the result is within half a step of the best grid point.
    """
    angles, scales = np.asarray(angles, float), np.asarray(scales, float)
    for name, grid in (("angles", angles), ("scales", scales)):
        if grid.ndim != 1 or len(grid) == 0 or (len(grid) > 1 and not (np.diff(grid) > 0).all()):
            raise UserError(f"rotation_search: {name} must be a non-empty increasing sequence")
    scores = np.array([[float(score_fn(float(a), float(s))) for s in scales] for a in angles])
    ia, js = np.unravel_index(int(np.argmax(scores)), scores.shape)
    yaw, scale = float(angles[ia]), float(scales[js])
    if len(angles) > 1:
        yaw += _parabola_vertex(scores[:, js], ia) * float(angles[1] - angles[0])
    if len(scales) > 1:
        scale += _parabola_vertex(scores[ia, :], js) * float(scales[1] - scales[0])
    return RotationSearch(yaw, scale, float(scores[ia, js]), scores)


@dataclass(frozen=True)
class TurnedMatch:
    """Where a turned and scaled query lies in the map.

    Attributes
    ----------
    x_px, y_px : float
        Map position of the query's centre.
    yaw, scale : float
        The query's yaw relative to the map (radians) and its scale (floor
        size of a query pixel in map pixels).
    score : float
        Schwartz score of the turned-back query at its place.
    second : float
        Score of the next distinct place in the first (unturned) search.
    """

    x_px: float
    y_px: float
    yaw: float
    scale: float
    score: float
    second: float


def _margin(shape: tuple[int, int], spread: float) -> int:
    """Border (px) to drop from a query turned/scaled by ``spread`` (radians or relative scale) so
    no reflected pixel remains, keeping at least 8 px of template."""
    h, w = shape
    return max(0, min(int(np.ceil(0.5 * max(h, w) * spread)) + 1, (min(h, w) - 8) // 2))


def _peak_away_from(scores: np.ndarray, centre: tuple[float, float], template_shape: tuple[int, int]) -> Peak:
    """Best placement whose window does not overlap the window centred on ``centre``."""
    x0, y0, x1, y1 = overlapping_placements(centre, template_shape)
    masked = scores.copy()
    masked[max(y0, 0):y1 + 1, max(x0, 0):x1 + 1] = 0.0
    return find_peak(masked)


def _first_place(searcher, features, gray: np.ndarray, yaws: Sequence[float], *, window, coarse: bool,
                 candidates: int, away_from) -> tuple[Peak, float]:
    """Best top-left place of the query turned back by each of a few yaws, and that yaw."""
    h, w = gray.shape
    best, best_yaw = Peak.none(), 0.0
    for yaw in yaws:
        m = _margin((h, w), abs(yaw))
        template = features(warp_view(gray, -yaw) if yaw else gray)[m:h - m, m:w - m]
        if away_from is not None:
            peak = _peak_away_from(searcher.scores(template), away_from, template.shape)
        else:
            shifted = None if window is None else tuple(v + m for v in window)
            peak = searcher.locate(template, window=shifted, coarse=coarse, candidates=candidates)
        if peak.score > best.score:
            best, best_yaw = peak.shifted(-m, -m), float(yaw)
    return best, best_yaw


def locate_turned(searcher, features: Callable[[np.ndarray], np.ndarray], gray: np.ndarray, *,
                  map_gray: np.ndarray, window=None, coarse: bool = True, candidates: int = 4,
                  first_yaws: Sequence[float] = tuple(np.radians((-2.0, 0.0, 2.0))),
                  scales: Sequence[float] = (0.97, 0.985, 1.0, 1.015, 1.03), radius_px: int = 4,
                  max_yaw: float = np.radians(6.0),
                  away_from: tuple[float, float] | None = None) -> TurnedMatch | None:
    """Locate a query that may be turned by a few degrees and scaled by a few percent.

    1. search the map with the query turned back by each of ``first_yaws``
       (inner part only: the turned corners are reflected border); a
       residual turn of a degree still leaves the query matching;
    2. estimate its yaw against the map's gray window at the best place
       (:func:`refine_yaw`, starting from that place's yaw);
    3. turn the query back by that yaw, try each scale, and search a small
       window around the first place; the best scale is refined by a
       parabola and searched once more.

    Parameters
    ----------
    searcher : methods.search.MapSearcher
        Searcher of the map's feature image.
    features : callable
        The method's ``features(gray)``.
    gray : ndarray
        float32 gray query.
    map_gray : ndarray
        The map's gray mosaic (same pixel grid as the features).
    window : (x0, y0, x1, y1), optional
        Top-left placements of the query for the first search (tracking);
        default all.
    coarse, candidates
        Options of the first search (see ``MapSearcher.locate``).
    first_yaws : sequence of float
        Yaws (radians) tried in the first search.
    scales : sequence of float
        Evenly spaced scales tried, increasing.
    radius_px : int
        Half-width of the window around the first place searched with the
        turned-back query.
    max_yaw : float
        Largest yaw believed (radians); estimates beyond it are clipped.
    away_from : (float, float), optional
        Map position of the query's true centre: the first search then
        ignores every placement overlapping it, giving the best *false*
        place (a null sample for :func:`methods.locate.calibration.null_crop_scores`).

    Returns
    -------
    TurnedMatch or None
        None when nothing matched at all (zero score).
    """
    h, w = gray.shape
    first, first_yaw = _first_place(searcher, features, gray, first_yaws, window=window, coarse=coarse,
                                    candidates=candidates, away_from=away_from)
    if first.score <= 0.0:
        return None
    ref = np.asarray(map_gray[first.iy:first.iy + h, first.ix:first.ix + w], np.float32)
    yaw = first_yaw
    if ref.shape == gray.shape:
        yaw = float(np.clip(refine_yaw(gray, ref, initial=first_yaw), -max_yaw, max_yaw))
    margin = _margin((h, w), abs(yaw) + max(abs(float(s) - 1.0) for s in scales))
    inner = (slice(margin, h - margin), slice(margin, w - margin))
    x0, y0 = first.ix + margin, first.iy + margin
    near = (x0 - radius_px, y0 - radius_px, x0 + radius_px, y0 + radius_px)

    def peak_at(scale: float) -> Peak:
        turned_back = warp_view(gray, -yaw, 1.0 / scale)
        return searcher.locate(features(turned_back)[inner], window=near, coarse=False)

    best = rotation_search(lambda _yaw, s: peak_at(s).score, [yaw], scales=scales)
    peak = peak_at(best.scale)
    if peak.score <= 0.0:
        return None
    th, tw = h - 2 * margin, w - 2 * margin
    return TurnedMatch(peak.x + (tw - 1) / 2.0, peak.y + (th - 1) / 2.0, yaw, best.scale, float(peak.score),
                       float(first.second))


def overlapping_placements(centre: tuple[float, float], template_shape: tuple[int, int]
                           ) -> tuple[int, int, int, int]:
    """Inclusive range ``(x0, y0, x1, y1)`` of top-left placements whose window overlaps the window
    centred on ``centre``: what a null sample of a false location must not answer."""
    th, tw = template_shape
    x0, y0 = centre[0] - (tw - 1) / 2.0, centre[1] - (th - 1) / 2.0
    return (math.floor(x0 - tw) + 1, math.floor(y0 - th) + 1, math.ceil(x0 + tw) - 1, math.ceil(y0 + th) - 1)


def _best_place(searcher, template: np.ndarray, *, window, coarse: bool, candidates: int,
                away_from) -> Peak:
    """Best top-left place of ``template`` in ``window``, or away from ``away_from`` (a null sample)."""
    exclude = None if away_from is None else overlapping_placements(away_from, template.shape)
    return searcher.locate(template, window=window, coarse=coarse, candidates=candidates, exclude=exclude)


def tensor_yaw(template: np.ndarray, map_features: np.ndarray, place: Peak, *, stride: int = 1) -> float:
    """Yaw of a query from its orientation-tensor features and the map's at its place: no search.

    For features whose phase is ``arg I20`` (such as I20/|I11|) the complex
    Schwartz score ignores a common phase, so the unturned search already
    finds a slightly turned query; the phase of the same scalar product,
    ``½·arg Σ map · conj(query)`` weighted towards the centre (pixels far
    from it are displaced by the turn), is then its yaw
    (:func:`estimate_yaw`), for the price of one scalar product.

    Parameters
    ----------
    template : ndarray of complex, (h, w)
        The query's features.
    map_features : ndarray of complex
        The map's feature image.
    place : Peak
        The query's top-left placement in the map.
    stride : int
        Use every ``stride``-th pixel in both axes (smooth features give the
        same yaw from every third pixel: 0.10–0.18° median error on the
        default queries either way).

    Returns
    -------
    float
        Yaw in radians (0 when the window leaves the map).
    """
    h, w = template.shape
    window = map_features[place.iy:place.iy + h, place.ix:place.ix + w]
    if window.shape != template.shape:
        return 0.0
    # vecdot conjugates its first argument and sums each row: no copy of the (strided) map window
    sampled = template[::stride, ::stride] * _centre_weights32(h, w)[::stride, ::stride]
    return 0.5 * float(np.angle(np.vecdot(sampled, window[::stride, ::stride]).sum()))


def turn_features(features: np.ndarray, yaw: float, *, scale: float = 1.0, margin: int = 0, stride: int = 1,
                  phase: bool = False) -> np.ndarray:
    """Orientation features of the query turned back by ``yaw`` (and ``scale``), by moving their pixels.

    Turning a picture by θ also multiplies its I20 by a common phase
    ``e^{-2iθ}``, which the complex Schwartz score ignores; so moving the
    feature pixels (bilinear, real and imaginary parts as two channels) is
    all a score needs, at a fraction of warping the gray picture and
    computing its features again. The tensor's filters are isotropic and a
    few per cent of scale change their width by as little, so the moved
    features are those of the warped picture (Schwartz scores above 0.995
    between the two for turns of 2–3° and scales of ±2 %,
    ``tests/test_rotation.py``).

    Parameters
    ----------
    features : ndarray of complex, (h, w)
    yaw : float
        The query's yaw (radians); the result is its features turned back by it.
    scale : float
        The query's scale: the result samples the features ``1/scale`` apart,
        as :func:`warp_view` with ``1/scale`` does the picture.
    margin : int
        Border dropped on each side (where the turn would bring in pixels from outside).
    stride : int
        Keep every ``stride``-th pixel of what is left, in both axes.
    phase : bool
        Also give the features the phase a turned-back picture's features
        have (``e^{2i·yaw}``), so that :func:`tensor_yaw` reads the yaw left
        after the turn; scores do not need it.

    Returns
    -------
    ndarray of complex64
        Pixel (i, j) is the turned-back feature at (margin + stride·i, margin + stride·j).
    """
    h, w = features.shape
    c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    cos, sin = np.cos(-yaw) / scale, np.sin(-yaw) / scale
    turn = np.array([[cos, -sin], [sin, cos]])
    # output pixel q samples the input at c + turn·(margin + stride·q − c) (warp_view's convention)
    m = np.hstack([turn * stride, (c + turn @ (np.array([margin, margin]) - c))[:, None]])
    size = ((w - 2 * margin - 1) // stride + 1, (h - 2 * margin - 1) // stride + 1)
    pairs = np.ascontiguousarray(features, np.complex64).view(np.float32).reshape(h, w, 2)
    turned = cv2.warpAffine(pairs, m, size, flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                            borderMode=cv2.BORDER_REFLECT_101)
    out = np.ascontiguousarray(turned).view(np.complex64)[..., 0]
    if phase:
        out *= np.complex64(np.exp(2j * yaw))
    return out


@functools.lru_cache(maxsize=16)
def _centre_weights32(h: int, w: int) -> np.ndarray:
    return centre_weights((h, w)).astype(np.float32)


#: The phase's yaw and the polish use every this many pixels of the features, for a ninth of the
#: cost: I20/|I11| is smoothed over σ = 2.5 px, so samples 3 px apart still resolve it.
SAMPLE_STRIDE = 3


def _polished(searcher, template: np.ndarray, first: Peak, turn: float, match: TurnedMatch,
              window) -> TurnedMatch:
    """``match`` at the place the query's features, turned back by ``turn``, climb to from ``first``.

    The unturned match of a turned query lies a little off its place (on the
    default dataset the bench's median error at 120×160 fell from 0.31 to
    0.18 mm with this, docs/performance.md). The score stays the unturned
    one (what the located threshold was calibrated on).
    """
    h, w = template.shape
    margin = _margin((h, w), abs(turn))
    turned = turn_features(template, turn, margin=margin, stride=SAMPLE_STRIDE)
    inner = None if window is None else tuple(v + margin for v in window)
    peak = searcher.climb(turned, first.shifted(margin, margin), window=inner, stride=SAMPLE_STRIDE)
    if peak.score <= 0.0:
        return match
    return replace(match, x_px=peak.x - margin + (w - 1) / 2.0, y_px=peak.y - margin + (h - 1) / 2.0)


def locate_robust(searcher, features: Callable[[np.ndarray], np.ndarray], gray: np.ndarray, *,
                  window=None, coarse: bool = True, candidates: int = 4,
                  yaws: Sequence[float] = tuple(np.radians((-2.0, 0.0, 2.0))),
                  scales: Sequence[float] = (0.98, 1.0, 1.02), radius_px: int = 6,
                  fallback_yaws: Sequence[float] = tuple(np.radians((-3.0, 3.0))),
                  threshold: float | None = None,
                  away_from: tuple[float, float] | None = None,
                  analytic_yaw: bool = False) -> TurnedMatch | None:
    """Locate a query that may be turned by a few degrees, at the cost of about one global search.

    1. one unturned global (or tracking-window) search gives the place;
       with ``analytic_yaw`` (orientation-tensor features) its yaw comes
       from the phase of the match (:func:`tensor_yaw`), its place is
       polished by the features turned back by that yaw (:func:`_polished`;
       not for null samples, whose place does not matter), and the answer is
       final when its score passes ``threshold``;
    2. around it (± ``radius_px``) the query is turned back and searched in
       that tiny window (each well under a millisecond; with ``analytic_yaw``
       its features are moved, :func:`turn_features`, instead of computed
       again from a warped picture):

       - with ``analytic_yaw``, once by the phase's yaw (final when it
         passes), then at each of ``scales``, refined by a parabola and
         searched once more;
       - otherwise by each of ``yaws``; the best yaw is refined by a
         parabola, then climbed at half the step until it is the best of
         three and refined by their parabola, then the scale the same way
         over ``scales`` (at the evaluated yaw), and the query searched once
         more at the refined yaw and scale;
    3. only when no score so far passes ``threshold`` (or when
       ``threshold`` is None, as for null samples) the global search is
       repeated with the query turned back by each of ``fallback_yaws``
       (bigger turns; moved features again with ``analytic_yaw``), each
       refined as in 2.

    The answer is the best-scoring match of every stage evaluated, and a
    stage is skipped only once a score has passed. So a query passes
    exactly when the maximum over all stages passes, which is the score of
    a null sample (``away_from`` set, ``threshold`` None: every stage runs):
    a calibrated threshold keeps its false-location rate.

    Parameters
    ----------
    searcher : methods.search.MapSearcher
        Searcher of the map's feature image.
    features : callable
        The method's ``features(gray)``.
    gray : ndarray
        float32 gray query.
    window : (x0, y0, x1, y1), optional
        Top-left placements of the unturned query to search (tracking); default all.
    coarse, candidates
        Options of the global searches (see ``MapSearcher.locate``).
    yaws : sequence of float
        Evenly spaced yaw offsets (radians, increasing) tried around each
        first place; with ``analytic_yaw``, the phase's yaw is clipped to
        their span widened by three half steps.
    scales : sequence of float
        Evenly spaced scales tried (increasing).
    radius_px : int
        Half-width of the window searched around a first place.
    fallback_yaws : sequence of float
        Yaws (radians) of the extra global searches.
    threshold : float, optional
        Score above which the remaining stages are skipped.
    away_from : (float, float), optional
        True map position of the query's centre: every placement
        overlapping it is ignored (a null sample of a false location).
    analytic_yaw : bool
        The features' phase is ``arg I20`` (I20/|I11|): take the yaw from it.

    Returns
    -------
    TurnedMatch or None
        None when nothing matched at all (zero score).
    """
    h, w = gray.shape
    spread = max(abs(float(v)) for v in yaws) + max(abs(float(s) - 1.0) for s in scales)
    step = 0.5 * (float(yaws[1]) - float(yaws[0])) if len(yaws) > 1 else 0.0
    max_turn = max(abs(float(v)) for v in yaws) + 3.0 * step
    offered: list[TurnedMatch] = []   # every answer a stage offers; the best is returned

    def passed() -> bool:
        return threshold is not None and any(m.score > threshold for m in offered)

    query = features(gray)

    def turned_back(yaw: float, scale: float, margin: int, *, phase: bool = False,
                    interpolation: int = cv2.INTER_CUBIC) -> np.ndarray:
        """The query's features turned back by ``yaw`` and ``scale``, ``margin`` dropped: orientation
        features moved (:func:`turn_features`; ``phase`` as there), others computed again from the
        picture warped with ``interpolation``."""
        if analytic_yaw:
            return turn_features(query, yaw, scale=scale, margin=margin, phase=phase)
        warped = (warp_view(gray, -yaw, 1.0 / scale, interpolation=interpolation)
                  if (yaw or scale != 1.0) else gray)
        return features(warped)[margin:h - margin, margin:w - margin]

    def window_search(first: Peak, first_w: int, first_h: int, margin: int):
        """``match_at(yaw, scale)``: the query turned back, searched ± ``radius_px`` around ``first``."""
        th, tw = h - 2 * margin, w - 2 * margin
        cx, cy = first.x + (first_w - 1) / 2.0, first.y + (first_h - 1) / 2.0
        x0, y0 = cx - (tw - 1) / 2.0, cy - (th - 1) / 2.0
        near = (x0 - radius_px, y0 - radius_px, x0 + radius_px, y0 + radius_px)

        @functools.lru_cache(maxsize=None)
        def match_at(yaw: float, scale: float) -> TurnedMatch:
            peak = searcher.locate(turned_back(yaw, scale, margin), window=near, coarse=False)
            return TurnedMatch(peak.x + (tw - 1) / 2.0, peak.y + (th - 1) / 2.0, yaw, scale,
                               float(max(peak.score, 0.0)), float(first.second))

        return match_at

    def refine_analytic(first: Peak, first_w: int, first_h: int, yaw: float) -> None:
        match_at = window_search(first, first_w, first_h, _margin((h, w), abs(yaw) + spread))
        offered.append(match_at(yaw, 1.0))
        if offered[-1].score > 0.0 and not passed():
            scale = rotation_search(lambda _a, s: match_at(yaw, s).score, [yaw], scales=scales).scale
            offered.append(match_at(yaw, scale))

    def refine_grid(first: Peak, first_w: int, first_h: int, seed_yaw: float) -> None:
        match_at = window_search(first, first_w, first_h, _margin((h, w), abs(seed_yaw) + spread))
        yaw = rotation_search(lambda a, _s: match_at(a, 1.0).score, [seed_yaw + float(v) for v in yaws]).yaw
        centre = yaw
        for _ in range(3 if step else 0):
            # a parabola over the coarse grid is biased near its ends: climb at half the step until
            # the middle of three yaws is the best, then refine by their parabola
            fine = rotation_search(lambda a, _s: match_at(a, 1.0).score, [centre - step, centre, centre + step])
            yaw, best = fine.yaw, int(np.argmax(fine.scores[:, 0]))
            if best == 1:
                break
            centre += (best - 1) * step
        # scales at the evaluated centre yaw (its scale-1 score is cached), then one search at the refined pair
        scale = rotation_search(lambda _a, s: match_at(centre, s).score, [centre], scales=scales).scale
        offered.append(match_at(yaw, scale))

    def stage(template: np.ndarray, margin: int, seed_yaw: float) -> None:
        shifted = None if window is None else tuple(v + margin for v in window)
        first = _best_place(searcher, template, window=shifted, coarse=coarse, candidates=candidates,
                            away_from=away_from)
        if first.score <= 0.0:
            return
        first_h, first_w = template.shape
        if not analytic_yaw:
            refine_grid(first, first_w, first_h, seed_yaw)
            return
        turn = min(max(tensor_yaw(template, searcher.image, first, stride=SAMPLE_STRIDE), -max_turn), max_turn)
        yaw = seed_yaw + turn
        offered.append(TurnedMatch(first.x + (first_w - 1) / 2.0, first.y + (first_h - 1) / 2.0, yaw, 1.0,
                                   float(first.score), float(first.second)))
        if away_from is None:   # the place only (a null sample needs only the score)
            offered[-1] = _polished(searcher, template, first, turn, offered[-1], shifted)
        if not passed():
            refine_analytic(first, first_w, first_h, yaw)

    stage(query, 0, 0.0)
    for seed_yaw in fallback_yaws:
        if passed():
            break
        m = _margin((h, w), abs(float(seed_yaw)))
        stage(turned_back(float(seed_yaw), 1.0, m, phase=True, interpolation=cv2.INTER_LANCZOS4), m, float(seed_yaw))
    matches = [m for m in offered if m.score > 0.0]
    return max(matches, key=lambda m: m.score) if matches else None
