"""Survey plans: the nominal pose of every stop, taken column by column.

The thesis (Section 4.1) drives the robot down column 1 stop by stop, then
column 2, and so on. Columns run along floor +y; successive columns step along
floor +x. Frame ``k`` of a survey is column ``k // stops``, stop ``k % stops``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..errors import UserError
from ._session import Pose, Session


@dataclass(frozen=True)
class SurveyPlan:
    """A grid of ``columns`` × ``stops`` survey stops.

    Attributes
    ----------
    columns, stops : int
        Grid size (the thesis: 9 × 17).
    column_step_mm, stop_step_mm : float
        Spacing between columns (along x) and between stops (along y); the
        thesis used 280 mm and 140 mm.
    origin_x_m, origin_y_m : float
        Floor position of the first stop's image centre.
    """

    columns: int = 9
    stops: int = 17
    column_step_mm: float = 280.0
    stop_step_mm: float = 140.0
    origin_x_m: float = 0.0
    origin_y_m: float = 0.0

    def __post_init__(self):
        if self.columns < 1 or self.stops < 1:
            raise UserError(f"survey plan: columns and stops must be >= 1, got {self.columns}×{self.stops}")
        if self.column_step_mm <= 0 or self.stop_step_mm <= 0:
            raise UserError("survey plan: column_step_mm and stop_step_mm must be > 0")

    def __len__(self) -> int:
        return self.columns * self.stops

    def grid_position(self, k: int) -> tuple[int, int]:
        """Return ``(column, stop)`` of the k-th frame of the survey."""
        return divmod(k, self.stops)

    def nominal_pose(self, k: int) -> Pose:
        """Nominal (commanded) pose of the k-th stop."""
        col, stop = self.grid_position(k)
        return Pose(self.origin_x_m + col * self.column_step_mm / 1000.0,
                    self.origin_y_m + stop * self.stop_step_mm / 1000.0, 0.0)

    def column_centres_m(self) -> np.ndarray:
        """Floor x (m) of every column's centre line."""
        return self.origin_x_m + np.arange(self.columns) * self.column_step_mm / 1000.0

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data) -> "SurveyPlan":
        if not isinstance(data, dict):
            raise UserError(f"survey plan: {str(data)[:60]!r} is not a table of fields; record the survey again "
                            "or give its grid (--grid COLUMNSxSTOPS)")
        known = set(cls.__dataclass_fields__)
        unknown = set(data) - known
        if unknown:
            raise UserError(f"survey plan: unknown field(s) {sorted(unknown)}; known: {sorted(known)}")
        return cls(**data)


def plan_of(session: Session) -> SurveyPlan:
    """The survey plan of a session: from its metadata, else fitted to its poses.

    A ``grid`` entry in the metadata (``record images --grid C×S``, an
    import's ``--grid``) names the columns and stops and the poses give the
    steps and origin. Otherwise inference clusters the recorded x positions
    into columns (a gap larger than 5 cm starts a new column), so sessions
    this project did not write work too, provided they were taken column by
    column.
    """
    if "plan" in session.meta and session.meta["plan"]:
        return SurveyPlan.from_dict(session.meta["plan"])
    poses = session.poses_array()
    if len(poses) == 0 or np.isnan(poses[:, :2]).any():
        raise UserError("survey has no plan in its metadata and not every frame has a pose; "
                        "record it with a plan or with poses")
    grid = session.meta.get("grid")
    if grid:
        return fit_grid(poses, int(grid["columns"]), int(grid["stops"]))
    xs = poses[:, 0]
    column_starts = [0] + [k for k in range(1, len(xs)) if abs(xs[k] - xs[k - 1]) > 0.05]
    stops = column_starts[1] - column_starts[0] if len(column_starts) > 1 else len(xs)
    columns = len(xs) // stops
    if columns * stops != len(xs):
        raise UserError(f"survey of {len(xs)} frames is not a regular grid of columns "
                        f"(first column has {stops} stops); give a plan")
    return fit_grid(poses, columns, stops)


def fit_grid(poses: np.ndarray, columns: int, stops: int) -> SurveyPlan:
    """The plan of ``columns`` × ``stops`` stops taken column by column at ``poses`` (N×3, metres).

    Raises
    ------
    UserError
        When the poses are not ``columns × stops`` in number.
    """
    if columns * stops != len(poses):
        raise UserError(f"a grid of {columns}×{stops} is {columns * stops} stops but the survey has "
                        f"{len(poses)} frames; give the grid it was taken on, or none (a free path)")
    grid = poses[:, :2].reshape(columns, stops, 2)
    col_step = float(np.median(np.diff(grid[:, 0, 0]))) * 1000 if columns > 1 else 280.0
    stop_step = float(np.median(np.diff(grid[0, :, 1]))) * 1000 if stops > 1 else 140.0
    if col_step == 0 or stop_step == 0:
        raise UserError(f"the poses do not step from column to column and stop to stop as a {columns}×{stops} "
                        "grid taken column by column; give the right grid, or none (a free path)")
    return SurveyPlan(columns, stops, abs(col_step), abs(stop_step), float(grid[0, 0, 0]), float(grid[0, 0, 1]))


#: Recorded yaws beyond this (degrees) are not a grid of stops taken facing one way.
GRID_YAW_DEG = 10.0


def grid_plan(session: Session) -> SurveyPlan | None:
    """The survey's grid of stops, or None when it is a free path (a drive, an imported dataset).

    A session is a grid when its metadata holds a plan, or when its poses
    fit one (:func:`plan_of`) with at least two stops a column and every
    recorded yaw within :data:`GRID_YAW_DEG` of 0. A metadata ``path`` other
    than ``grid`` (the synthetic drives) is a free path.
    """
    if session.meta.get("plan"):
        return SurveyPlan.from_dict(session.meta["plan"])
    if session.meta.get("path") not in (None, "", "grid"):
        return None
    try:
        plan = plan_of(session)
    except UserError:
        return None
    yaws = session.poses_array()[:, 2]
    turned = np.degrees(np.abs(np.angle(np.exp(1j * yaws))))
    if plan.stops < 2 or len(plan) != len(session) or np.nanmax(turned, initial=0.0) > GRID_YAW_DEG:
        return None
    return plan
