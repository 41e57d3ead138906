"""A tiny synthetic survey with planted frame positions, shared by the mosaic and method tests.

The floor is smooth random texture (Gaussian-filtered noise at two scales,
plus a faint grain along x so the orientation features have something to
hold on to). Frames are cut from it at the plan's nominal positions plus
planted whole-pixel errors, with a per-frame gain, offset and sensor noise,
as a robot that stops a few millimetres off would take them. The recorded
poses are the nominal ones: the truth is only in ``Survey.tops``.
"""

from __future__ import annotations

from dataclasses import dataclass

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


def test_frames_are_cut_at_the_planted_positions():
    survey = make_survey(noise=0.0)
    frame = survey.session.frames[7].image.astype(float)
    x, y = survey.tops[7].astype(int)
    truth = survey.texture[y:y + FRAME[0], x:x + FRAME[1]].astype(float)
    assert np.corrcoef(frame.ravel(), truth.ravel())[0, 1] > 0.999
    assert np.abs(survey.tops - np.rint(survey.tops)).max() == 0


def test_survey_is_deterministic_and_errors_are_planted():
    a, b = make_survey(seed=4), make_survey(seed=4)
    np.testing.assert_array_equal(a.tops, b.tops)
    np.testing.assert_array_equal(a.session.frames[3].image, b.session.frames[3].image)
    nominal = np.array([[c * 224.0, s * 112.0] for c in range(3) for s in range(5)])
    errors = a.tops - a.tops[0] - nominal
    assert np.abs(errors).max() <= 6 and np.abs(errors).max() > 0
