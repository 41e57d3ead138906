"""Tiny synthetic surveys with planted frame positions, shared by the mosaic and method tests.

The floor is smooth random texture (Gaussian-filtered noise at two scales,
plus a faint grain along x so the orientation features have something to
hold on to). Frames are cut from it at the plan's nominal positions plus
planted whole-pixel errors, with a per-frame gain, offset and sensor noise,
as a robot that stops a few millimetres off would take them. The recorded
poses are the nominal ones: the truth is only in ``Survey.tops``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from groundmap.datasets import Frame, Pose, Session, SurveyPlan

MM_PER_PX = 1.25
FRAME = (240, 320)


@dataclass
class Survey:
    """A survey session and what was planted in it."""

    session: Session
    texture: np.ndarray          # uint8 floor picture the frames were cut from
    tops: np.ndarray             # (N, 2) true top-left pixel of every frame in the texture
    plan: SurveyPlan
    origin: np.ndarray           # texture pixel of the plan's first stop's top-left (floor origin)

    def true_centres(self) -> np.ndarray:
        """True centre of every frame in texture pixels."""
        h, w = FRAME
        return self.tops + ((w - 1) / 2.0, (h - 1) / 2.0)

    def floor_of(self, u: float, v: float) -> tuple[float, float]:
        """True floor position (m) of texture pixel (u, v) (the plan's first stop centre is (0, 0))."""
        h, w = FRAME
        du, dv = np.array([u, v]) - self.origin - ((w - 1) / 2.0, (h - 1) / 2.0)
        return float(du * MM_PER_PX / 1000), float(dv * MM_PER_PX / 1000)

    def crop(self, x: int, y: int, h: int, w: int) -> np.ndarray:
        """The texture's h×w picture with top-left (x, y): a query with known truth."""
        return self.texture[y:y + h, x:x + w].copy()


def make_texture(shape: tuple[int, int], seed: int) -> np.ndarray:
    """uint8 random floor texture, smooth at the scale of a few pixels."""
    rng = np.random.default_rng(seed)
    fine = ndimage.gaussian_filter(rng.standard_normal(shape), 1.5)
    coarse = ndimage.gaussian_filter(rng.standard_normal(shape), 5.0)
    grain = ndimage.gaussian_filter(rng.standard_normal(shape), (1.0, 6.0))
    texture = fine / fine.std() + 0.7 * coarse / coarse.std() + 0.5 * grain / grain.std()
    return np.clip(128 + 32 * texture / texture.std(), 0, 255).astype(np.uint8)


def make_survey(*, columns: int = 3, stops: int = 5, error_px: int = 3, seed: int = 0,
                noise: float = 1.0) -> Survey:
    """A columns × stops survey at the thesis's steps (224 px between columns, 112 between stops)."""
    plan = SurveyPlan(columns=columns, stops=stops)
    rng = np.random.default_rng(seed + 1)
    h, w = FRAME
    col_step = plan.column_step_mm / MM_PER_PX
    stop_step = plan.stop_step_mm / MM_PER_PX
    margin = error_px + 2
    texture = make_texture((int((stops - 1) * stop_step) + h + 2 * margin,
                            int((columns - 1) * col_step) + w + 2 * margin), seed)
    frames, tops = [], []
    for k in range(len(plan)):
        col, stop = plan.grid_position(k)
        top = np.array([margin + col * col_step, margin + stop * stop_step]) \
            + rng.integers(-error_px, error_px + 1, 2)
        x, y = int(top[0]), int(top[1])
        picture = texture[y:y + h, x:x + w].astype(np.float64)
        picture = rng.uniform(0.9, 1.1) * picture + rng.uniform(-6, 6) + rng.normal(0, noise, picture.shape)
        nominal = plan.nominal_pose(k)
        frames.append(Frame(index=k, stamp_ns=k * 1_000_000_000,
                            image=np.clip(np.rint(picture), 0, 255).astype(np.uint8),
                            pose=Pose(nominal.x_m, nominal.y_m, 0.0)))
        tops.append(top)
    session = Session(frames, mm_per_px=MM_PER_PX, role="survey", meta={"plan": plan.to_dict()})
    return Survey(session, texture, np.array(tops, float), plan, np.array([margin, margin], float))


def texture_to_map(gmap, survey: Survey) -> np.ndarray:
    """Translation from texture pixels to map pixels (the mosaic places frames at their truth)."""
    used = ~np.isnan(gmap.placements[:, 0])
    offsets = gmap.placements[used, :2] - survey.true_centres()[used]
    assert np.abs(offsets - offsets[0]).max() <= 1.0, "mosaic misplaced a frame"
    return offsets.mean(axis=0)


# A 3 × 5 grid of 120 × 160 frames on a smooth floor, at planted sub-pixel positions.
GRID_H, GRID_W = 120, 160
GRID_PLAN = SurveyPlan(columns=3, stops=5, column_step_mm=140.0, stop_step_mm=70.0,
                       origin_x_m=0.15, origin_y_m=0.12)   # steps of 112 and 56 px


def grid_survey(seed=0):
    """Frames of a smooth random floor at planted sub-pixel positions, recorded at the plan's."""
    rng = np.random.default_rng(seed)
    floor = cv2.GaussianBlur(rng.standard_normal((700, 700)).astype(np.float32), (0, 0), 2.0)
    floor = 128 + 40 * floor / floor.std()
    frames, truth = [], []
    for k in range(len(GRID_PLAN)):
        nominal = GRID_PLAN.nominal_pose(k)
        x_px, y_px = np.array([nominal.x_m, nominal.y_m]) * 1000 / MM_PER_PX + rng.uniform(-5, 5, 2)
        m = np.array([[1.0, 0.0, x_px - (GRID_W - 1) / 2], [0.0, 1.0, y_px - (GRID_H - 1) / 2]])
        image = cv2.warpAffine(floor, m, (GRID_W, GRID_H), flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP)
        # the light changes from frame to frame, and not only multiplicatively (thesis 5.2.1)
        angle = rng.uniform(0, 2 * np.pi)
        ramp = (np.cos(angle) * np.arange(GRID_W)[None, :] / GRID_W + np.sin(angle) * np.arange(GRID_H)[:, None] / GRID_H)
        image = rng.uniform(0.8, 1.2) * image + rng.uniform(-15, 15) + 25 * ramp
        image += rng.normal(0, 8.0, image.shape)
        frames.append(Frame(k, k * 10**9, np.clip(image, 0, 255).astype(np.uint8), nominal))
        truth.append([x_px * MM_PER_PX / 1000, y_px * MM_PER_PX / 1000, 0.0])
    meta = {"plan": GRID_PLAN.to_dict(), "true_poses": truth}
    return Session(frames, MM_PER_PX, "survey", meta), np.array(truth)[:, :2] * 1000 / MM_PER_PX
