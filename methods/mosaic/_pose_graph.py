"""Place every survey frame at once from pairwise offsets (a robust pose graph).

The thesis chains frames one after another, so a 1 px error per seam grows
to many pixels at the end of a column (Section 5.2.1). Here every measured
pair ``(i, j)`` says "frame j's centre lies ``(dx, dy)`` from frame i's";
with redundant pairs (along columns, across columns, diagonals) the
placements that agree best with all of them are found by weighted least
squares. Bad pairs are down-weighted by iteratively reweighted least squares
(IRLS) with a Huber or Cauchy loss and flagged as outliers. A weak prior
(the recorded poses in map pixels) fixes the gauge (where the whole map
sits) and places frames no accepted pair reaches, without bending the
pair-consistent solution.

With ``rotation=True`` each frame also gets a yaw θ. A pair offset is then
measured in the frames' own axes, ``p_j − p_i ≈ R(θ̄) d`` with θ̄ the mean
yaw of the pair, optionally with a measured relative yaw ``θ_j − θ_i ≈ dθ``;
the model is linearised about the current yaws at every iteration
(Gauss–Newton inside IRLS), which is exact enough for the few degrees a
robot turns.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import splu, spsolve

LOSSES = ("huber", "cauchy")


@dataclass
class SolveResult:
    """Placements solved from a pair graph.

    Attributes
    ----------
    placements : ndarray, shape (n, 3)
        ``(x_px, y_px, yaw)`` of every frame centre (yaw 0 unless solved).
    residuals : ndarray, shape (m, 2)
        Per input pair, measured offset minus solved offset (px); NaN rows
        for pairs that were not usable (non-finite or zero weight).
    inliers : ndarray of bool, shape (m,)
        Pairs consistent with the solution (residual ≤ ``inlier_px``).
    report : dict
        JSON-serialisable summary (iterations, counts, RMS, components).
    """

    placements: np.ndarray
    residuals: np.ndarray
    inliers: np.ndarray
    report: dict = field(default_factory=dict)

    @property
    def residual_norms(self) -> np.ndarray:
        """Length of each pair's residual (px), NaN for unusable pairs."""
        return np.hypot(self.residuals[:, 0], self.residuals[:, 1])


def _as_pairs(pairs, n: int) -> np.ndarray:
    """Pairs as an (m, 6) float array ``i, j, dx, dy, dθ, weight`` (dθ NaN when not given)."""
    arr = np.asarray(pairs, float)
    if arr.size == 0:
        return np.zeros((0, 6))
    if arr.ndim != 2 or arr.shape[1] not in (5, 6):
        raise ValueError(f"pairs must have shape (m, 5) = (i, j, dx, dy, weight) or (m, 6) = "
                         f"(i, j, dx, dy, dtheta, weight), got {arr.shape}")
    if arr.shape[1] == 5:
        arr = np.column_stack([arr[:, :4], np.full(len(arr), np.nan), arr[:, 4]])
    idx = arr[:, :2]
    if (idx != np.round(idx)).any() or (idx < 0).any() or (idx >= n).any():
        raise ValueError(f"pair indices must be integers in [0, {n})")
    if (arr[:, 0] == arr[:, 1]).any():
        raise ValueError("a pair must join two different frames (i != j)")
    return arr


def _robust_weights(norms: np.ndarray, loss: str, scale: float) -> np.ndarray:
    """IRLS weight ψ(r)/r of each residual length for the chosen loss."""
    r = norms / scale
    if loss == "huber":
        return np.where(r <= 1.0, 1.0, 1.0 / np.maximum(r, 1e-12))
    return 1.0 / (1.0 + r * r)


class _Problem:
    """The linearised least-squares system of one IRLS step."""

    def __init__(self, n: int, pairs: np.ndarray, prior: np.ndarray | None, prior_weight: float,
                 rotation: bool, yaw_lever_px: float):
        self.n, self.pairs, self.prior = n, pairs, prior
        self.prior_weight, self.rotation, self.lever = prior_weight, rotation, yaw_lever_px
        self.i = pairs[:, 0].astype(int)
        self.j = pairs[:, 1].astype(int)
        self.unknowns = 3 * n if rotation else 2 * n

    def predicted(self, x: np.ndarray) -> np.ndarray:
        """Measured offsets rotated into map axes by the pairs' mean yaw, shape (m, 2)."""
        d = self.pairs[:, 2:4]
        if not self.rotation:
            return d
        mean_yaw = 0.5 * (x[2 * self.n + self.i] + x[2 * self.n + self.j])
        c, s = np.cos(mean_yaw), np.sin(mean_yaw)
        return np.column_stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]])

    def residuals(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Translation residuals (m, 2) and yaw residuals (m,) of the non-linear model at ``x``."""
        n = self.n
        moved = np.column_stack([x[self.j] - x[self.i], x[n + self.j] - x[n + self.i]])
        trans = self.predicted(x) - moved
        if self.rotation:
            yaw = self.pairs[:, 4] - (x[2 * n + self.j] - x[2 * n + self.i])
        else:
            yaw = np.full(len(self.pairs), np.nan)
        return trans, yaw

    def solve(self, x0: np.ndarray, pair_weights: np.ndarray) -> np.ndarray:
        """One weighted linear least-squares solve, linearised about ``x0``."""
        system = _Rows()
        w = np.sqrt(pair_weights)
        self._pair_rows(system, x0, w)
        if self.rotation:
            self._yaw_rows(system, w)
        if self.prior is not None:
            self._prior_rows(system)
        # Gauge: a connected component that no prior reaches is centred on the origin
        # (its mean is otherwise undetermined), so the system is always regular.
        self._gauge_rows(system, pair_weights > 0)
        a, b = system.matrix(self.unknowns)
        # Normal equations, solved directly (sparse LU): exact and fast at survey sizes.
        normal, rhs_n = (a.T @ a).tocsc(), a.T @ b
        pin = self._yaw_pin()
        if pin is None:
            return spsolve(normal, rhs_n)
        return _solve_with_row(normal, rhs_n, *pin)

    def _pair_rows(self, system: "_Rows", x0: np.ndarray, w: np.ndarray) -> None:
        """Each pair's offset, one row per axis (with the yaw terms of the rotated offset)."""
        n, m = self.n, len(self.pairs)
        rd = self.predicted(x0)
        k = np.arange(m)
        for axis in (0, 1):
            rows, cols, vals = [k, k], [axis * n + self.j, axis * n + self.i], [np.ones(m), -np.ones(m)]
            target = rd[:, axis].copy()
            if self.rotation:
                # d/dθ̄ of R(θ̄)d is J·R(θ̄)d with J = [[0, -1], [1, 0]]; θ̄ = (θ_i + θ_j) / 2.
                drot = -rd[:, 1] if axis == 0 else rd[:, 0]
                mean_yaw = 0.5 * (x0[2 * n + self.i] + x0[2 * n + self.j])
                rows += [k, k]
                cols += [2 * n + self.i, 2 * n + self.j]
                vals += [-0.5 * drot, -0.5 * drot]
                target -= drot * mean_yaw
            system.add(rows, cols, vals, target, w, m)

    def _yaw_rows(self, system: "_Rows", w: np.ndarray) -> None:
        """The measured relative yaws, where the pairs give one."""
        n = self.n
        has_yaw = np.flatnonzero(np.isfinite(self.pairs[:, 4]))
        k = np.arange(len(has_yaw))
        system.add([k, k], [2 * n + self.j[has_yaw], 2 * n + self.i[has_yaw]], [np.ones(len(k)), -np.ones(len(k))],
                   self.pairs[has_yaw, 4], w[has_yaw] * self.lever, len(k))

    def _prior_rows(self, system: "_Rows") -> None:
        """Every known prior coordinate, weighted by ``prior_weight`` (yaw at the lever)."""
        blocks = [(0, self.prior[:, 0], 1.0), (1, self.prior[:, 1], 1.0)]
        if self.rotation:
            blocks.append((2, self.prior[:, 2], self.lever))
        for axis, values, lever in blocks:
            known = np.flatnonzero(np.isfinite(values))
            k = np.arange(len(known))
            system.add([k], [axis * self.n + known], [np.ones(len(k))], values[known],
                       np.full(len(k), np.sqrt(self.prior_weight) * lever), len(k))

    def _gauge_rows(self, system: "_Rows", linked: np.ndarray) -> None:
        """One row centring each connected component that no prior reaches, per unknown axis."""
        n = self.n
        graph = coo_matrix((np.ones(int(linked.sum())), (self.i[linked], self.j[linked])), shape=(n, n))
        labels = connected_components(graph, directed=False)[1]
        for axis in range(self.unknowns // n):
            anchored = (np.zeros(n, bool) if self.prior is None else np.isfinite(self.prior[:, axis]))
            for label in np.unique(labels):
                members = np.flatnonzero(labels == label)
                if anchored[members].any():
                    continue
                system.add([np.zeros(len(members), int)], [axis * n + members], [np.full(len(members), 1.0 / len(members))],
                           np.zeros(1), np.ones(1), 1)

    def _yaw_pin(self) -> tuple[np.ndarray, float] | None:
        """The row pinning the mean yaw to the prior's, or None without a yaw prior.

        A weak prior alone leaves the whole map free to turn, and Gauss–Newton then
        creeps along that turn for many steps. The pin is one row over every yaw; as
        a row of the matrix it would make the normal equations' yaw block dense (n²
        entries: 11 s a solve for 2,520 frames), so it is added as a rank-one term
        (:func:`_solve_with_row`).
        """
        if not (self.rotation and self.prior is not None and np.isfinite(self.prior[:, 2]).any()):
            return None
        known = np.flatnonzero(np.isfinite(self.prior[:, 2]))
        pin = np.zeros(self.unknowns)
        pin[2 * self.n + known] = self.lever / len(known)
        return pin, self.lever * self.prior[known, 2].mean()


class _Rows:
    """The rows of a sparse weighted least-squares system, added block by block."""

    def __init__(self):
        self.rows, self.cols, self.vals, self.rhs, self.sqrt_w = [], [], [], [], []
        self.count = 0

    def add(self, rows: list, cols: list, vals: list, rhs: np.ndarray, sqrt_w: np.ndarray, height: int) -> None:
        """A block of ``height`` rows: entries at block rows ``rows`` (each list item an array), columns and values."""
        self.rows += [self.count + r for r in rows]
        self.cols += cols
        self.vals += vals
        self.rhs.append(rhs)
        self.sqrt_w.append(sqrt_w)
        self.count += height

    def matrix(self, unknowns: int):
        """The weighted system ``(A, b)``: ``A`` as CSR, every row times its weight's square root."""
        sqrt_w = np.concatenate(self.sqrt_w)
        r = np.concatenate(self.rows)
        a = coo_matrix((np.concatenate(self.vals) * sqrt_w[r], (r, np.concatenate(self.cols))),
                       shape=(self.count, unknowns)).tocsr()
        return a, np.concatenate(self.rhs) * sqrt_w


def _solve_with_row(normal, rhs: np.ndarray, row: np.ndarray, value: float) -> np.ndarray:
    """Least squares with one more equation ``row · x = value``: ``(N + r rᵀ) x = rhs + r·value``, by the
    Sherman–Morrison formula on one sparse LU of ``N`` (which the priors keep regular)."""
    lu = splu(normal)
    y = lu.solve(rhs + row * value)
    z = lu.solve(row)
    return y - z * (row @ y) / (1.0 + row @ z)


def _prior_array(prior, n: int, rotation: bool) -> np.ndarray | None:
    """The prior as (n, 3) with NaN where nothing is known (every yaw without ``rotation``), or None."""
    if prior is None:
        return None
    prior_arr = np.full((n, 3), np.nan)
    p = np.asarray(prior, float)
    if p.shape[0] != n or p.shape[1] not in (2, 3):
        raise ValueError(f"prior must have shape ({n}, 2) or ({n}, 3), got {p.shape}")
    prior_arr[:, : p.shape[1]] = p
    if not rotation:
        prior_arr[:, 2] = np.nan
    return prior_arr


def _iterate(problem: _Problem, x: np.ndarray, base_w: np.ndarray, weights_of, tol_px: float,
             iterations: int) -> tuple[np.ndarray, int]:
    """Re-solve with weights of the current solution until the largest update is below ``tol_px``
    (yaw updates counted in pixels at the lever); the solution and the solves it took."""
    n = problem.n
    for done in range(1, iterations + 1):
        x_new = problem.solve(x, base_w * weights_of(x))
        change = np.abs(x_new - x)
        if problem.rotation:
            change[2 * n:] *= problem.lever
        x = x_new
        if not len(x) or change.max() < tol_px:
            return x, done
    return x, iterations


def _inlier_report(problem: _Problem, trans: np.ndarray, yaw_res: np.ndarray, inl_used: np.ndarray) -> dict:
    """What the inlier pairs say of the solution: counts, residuals, components, frames they miss."""
    n = problem.n
    graph = coo_matrix((np.ones(int(inl_used.sum())), (problem.i[inl_used], problem.j[inl_used])), shape=(n, n))
    touched = np.zeros(n, bool)
    touched[problem.i[inl_used]] = touched[problem.j[inl_used]] = True
    norms = np.hypot(trans[inl_used, 0], trans[inl_used, 1])
    report = {"inlier_pairs": int(inl_used.sum()), "outlier_pairs": int(len(inl_used) - inl_used.sum()),
              "rms_inlier_residual_px": float(np.sqrt(np.mean(norms ** 2))) if len(norms) else None,
              "max_inlier_residual_px": float(norms.max()) if len(norms) else None,
              "components": int(connected_components(graph, directed=False)[0]),
              "frames_without_inlier_pair": [int(k) for k in np.flatnonzero(~touched)]}
    if problem.rotation and np.isfinite(yaw_res[inl_used]).any():
        report["rms_inlier_yaw_residual_deg"] = float(np.degrees(np.sqrt(np.nanmean(yaw_res[inl_used] ** 2))))
    return report


def solve_placements(n: int, pairs, *, prior: np.ndarray | None = None, prior_weight: float = 1e-3,
                     rotation: bool = False, loss: str = "huber", scale_px: float = 1.0,
                     inlier_px: float = 3.0, yaw_lever_px: float = 100.0,
                     iterations: int = 50) -> SolveResult:
    """Solve all frame placements from pairwise offsets by robust weighted least squares.

    Parameters
    ----------
    n : int
        Number of frames.
    pairs : array_like, shape (m, 5) or (m, 6)
        Rows ``(i, j, dx, dy, weight)`` or ``(i, j, dx, dy, dtheta, weight)``:
        frame j's centre lies ``(dx, dy)`` px from frame i's (in map axes,
        or with ``rotation`` in the pair's mean frame axes) and, when
        ``dtheta`` is finite, ``yaw_j − yaw_i ≈ dtheta`` (radians). The
        weight is the pair's inverse variance relative to the others; rows
        with a non-finite offset or weight ≤ 0 are ignored.
    prior : ndarray, shape (n, 2) or (n, 3), optional
        Recorded placements (px, and yaw) every frame is pulled towards;
        NaN entries carry no prior. Without one the gauge is fixed by
        centring each connected component on the origin.
    prior_weight : float
        Weight of each prior coordinate relative to a pair of weight 1.
        Keep it small: the prior should fix where the map sits, not bend it.
    rotation : bool
        Also solve a yaw per frame (linearised small rotations).
    loss : {"huber", "cauchy"}
        Robust loss on each pair's residual length. Cauchy (non-convex,
        rejects gross outliers harder) starts from the Huber solution.
    scale_px : float
        Residual length (px) where the loss leaves the quadratic regime.
    inlier_px : float
        Pairs whose final residual is at most this long are inliers; the
        placements are refitted on the inliers alone.
    yaw_lever_px : float
        Converts a yaw residual to pixels (a frame's half size) so yaw and
        offset rows are weighted comparably.
    iterations : int
        Maximum IRLS iterations per loss.

    Returns
    -------
    SolveResult
    """
    if loss not in LOSSES:
        raise ValueError(f"loss must be one of {LOSSES}, not {loss!r}")
    if n < 1:
        raise ValueError("n must be >= 1")
    all_pairs = _as_pairs(pairs, n)
    usable = np.isfinite(all_pairs[:, 2:4]).all(axis=1) & np.isfinite(all_pairs[:, 5]) & (all_pairs[:, 5] > 0)
    prior_arr = _prior_array(prior, n, rotation)
    problem = _Problem(n, all_pairs[usable], prior_arr, prior_weight, rotation, yaw_lever_px)
    x = np.zeros(problem.unknowns)
    if prior_arr is not None:
        x = np.nan_to_num(prior_arr[:, : 3 if rotation else 2].T.ravel())
    x, total_iterations = _robust_fit(problem, x, loss, scale_px, inlier_px, iterations)
    return _result(problem, x, all_pairs, usable, inlier_px,
                   {"loss": loss, "scale_px": scale_px, "inlier_px": inlier_px, "prior_weight": prior_weight,
                    "rotation": rotation, "iterations": total_iterations})


def _residual_lengths(problem: _Problem, x: np.ndarray) -> np.ndarray:
    """Length of every used pair's offset residual (px) at the solution ``x``."""
    trans = problem.residuals(x)[0]
    return np.hypot(trans[:, 0], trans[:, 1])


def _robust_fit(problem: _Problem, x: np.ndarray, loss: str, scale_px: float, inlier_px: float,
                iterations: int) -> tuple[np.ndarray, int]:
    """IRLS under the loss (Cauchy starting from Huber), then a refit on the inliers alone; the solution
    and the solves it took.

    IRLS only has to tell inliers from outliers, so a loose tolerance suffices
    (it converges slowly along weakly determined modes); the refit on the
    inliers is plain Gauss–Newton and converges fast and exactly.
    """
    base_w = problem.pairs[:, 5]
    total = 0
    for stage in (("huber", "cauchy") if loss == "cauchy" else ("huber",)):
        x, done = _iterate(problem, x, base_w,
                           lambda x_now, stage=stage: _robust_weights(_residual_lengths(problem, x_now), stage,
                                                                      scale_px), 0.05, iterations)
        total += done
    inliers = (_residual_lengths(problem, x) <= inlier_px).astype(float)
    x, done = _iterate(problem, x, base_w, lambda _x: inliers, 1e-6, iterations)
    return x, total + done


def _result(problem: _Problem, x: np.ndarray, all_pairs: np.ndarray, usable: np.ndarray, inlier_px: float,
            report: dict) -> SolveResult:
    """The placements, per-pair residuals and inliers of the solution ``x`` over every input pair."""
    n = problem.n
    trans, yaw_res = problem.residuals(x)
    inl_used = np.hypot(trans[:, 0], trans[:, 1]) <= inlier_px
    placements = np.zeros((n, 3))
    placements[:, 0], placements[:, 1] = x[:n], x[n:2 * n]
    if problem.rotation:
        placements[:, 2] = x[2 * n:]
    residuals = np.full((len(all_pairs), 2), np.nan)
    residuals[usable] = trans
    inliers = np.zeros(len(all_pairs), bool)
    inliers[usable] = inl_used
    report.update({"pairs": int(len(all_pairs)), "usable_pairs": int(usable.sum()),
                   **_inlier_report(problem, trans, yaw_res, inl_used)})
    return SolveResult(placements, residuals, inliers, report)
