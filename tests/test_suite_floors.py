"""The suite's floors and query sets: texture floors at their scale, fitted plans, the hard set's physics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundmap.datasets import read_session
from groundmap.datasets.errors import UserError
from groundmap.datasets.session import Pose
from groundmap.datasets.synthetic import Camera, DayLight, Floor, render_view
from groundmap.datasets.synthetic.dataset import fitted_floor, record_dataset
from groundmap.datasets.synthetic.geometry import fitted_plan, survey_footprint, view_corners
from groundmap.datasets.synthetic.hard import HardConditions, frame_optics
from groundmap.datasets.synthetic.lighting import LightingModel, sunlit
from groundmap.datasets.synthetic.optics import Optics
from groundmap.datasets.synthetic.survey import offmap_poses, query_poses
from groundmap.datasets.synthetic.textured import TEXTURE_MM_PER_PX, TEXTURES, load_texture, texture_size_mm

FLAT = DayLight()
CLEAN = Camera(corner_illumination=1.0, electrons_at_white=1e9, read_noise_electrons=0.0)


def _card(image: np.ndarray, mm_per_px: float = 0.625) -> Floor:
    """A hand-made floor centred on (0, 0)."""
    rows, cols = image.shape[:2]
    return Floor(np.ascontiguousarray(image), mm_per_px, -(cols - 1) / 2 * mm_per_px / 1000,
                 -(rows - 1) / 2 * mm_per_px / 1000, "card", 0)


def test_no_camera_frame_samples_finer_than_a_texture():
    # The hard set's smallest scale is 1 - 3 sigma; the camera must not resolve more than the texture holds.
    smallest = Camera().mm_per_px * (1 - 3 * HardConditions().scale_pct / 100)
    assert smallest >= TEXTURE_MM_PER_PX - 1e-9
    for name in TEXTURES:
        rows, cols = load_texture(name).shape[:2]
        assert texture_size_mm(name) == pytest.approx((cols * TEXTURE_MM_PER_PX, rows * TEXTURE_MM_PER_PX))


@pytest.mark.parametrize("name", ["ring_concrete", "asphalt"])
def test_texture_floor_holds_its_fitted_survey_and_offmap_views(name):
    camera = Camera()
    truth, plan = fitted_floor(name, camera)
    width_mm, height_mm = texture_size_mm(name)
    assert truth.width_mm == pytest.approx(width_mm, abs=0.7) and truth.height_mm == pytest.approx(height_mm, abs=0.7)
    x0, y0, x1, y1 = truth.extent_m()
    fx0, fy0, fx1, fy1 = survey_footprint(plan, camera)
    assert fx0 > x0 and fy0 > y0 and fx1 < x1 and fy1 < y1
    # one more column or stop would not fit (the plan is the largest at the thesis's steps)
    assert fx1 + plan.column_step_mm / 1000 > x1 - 0.02 or plan.columns * 280 + 400 > width_mm - 40
    poses, scales = offmap_poses(truth.extent_m(), plan, seed=0, count=30, camera=camera)
    for pose, scale in zip(poses, scales):
        corners = view_corners(camera, pose, scale)
        assert (corners[:, 1] > fy1 + 0.019).all()             # below the survey, none of it seen
        assert (corners[:, 0] > x0).all() and (corners[:, 0] < x1).all() and (corners[:, 1] < y1).all()


def test_fitted_plan_refuses_a_floor_too_small():
    with pytest.raises(UserError, match="cannot hold"):
        fitted_plan(500, 500, Camera())


def test_query_poses_share_within_queries_over_columns():
    plan, _ = fitted_plan(2406, 2406, Camera())
    poses, _ = query_poses(plan, seed=1, within=20, between=4)
    xs = np.array([p.x_m for p in poses[:20]])
    column = np.argmin(np.abs(xs[:, None] - plan.column_centres_m()[None, :]), axis=1)
    counts = np.bincount(column, minlength=plan.columns)
    assert counts.sum() == 20 and counts.max() - counts.min() <= 1


def _edge_variance(image: np.ndarray) -> float:
    """Variance (px²) of the line spread of a horizontal step edge: the second moment of the profile's slope."""
    linear = (image.astype(float) / 255) ** 2.2
    slope = np.diff(linear.mean(axis=1))
    x = np.arange(slope.size)
    mean = (slope * x).sum() / slope.sum()
    return float((slope * (x - mean) ** 2).sum() / slope.sum())


def test_motion_blur_smears_along_travel_and_defocus_by_its_disc():
    # A horizontal edge (dark above, bright below): a smear along y widens it, along x it does not.
    card = np.full((900, 1100, 3), 40, np.uint8)
    card[450:] = 220
    floor = _card(card)
    rng = np.random.default_rng(0)

    def width(optics):
        image = render_view(floor, Pose(0, 0, 0), camera=CLEAN, lighting=FLAT, rng=rng, optics=optics)
        return _edge_variance(image[..., 1])

    sharp = width(Optics())
    along = width(Optics(motion_blur_px=3.0, travel_angle=math.pi / 2))
    across = width(Optics(motion_blur_px=3.0, travel_angle=0.0))
    assert along - sharp == pytest.approx(3.0 ** 2 / 12, abs=0.15)      # a box of 3 px adds L²/12
    assert across - sharp == pytest.approx(0.0, abs=0.05)
    defocus = width(Optics(defocus_radius_px=1.0))
    assert defocus - sharp == pytest.approx(1.0 ** 2 / 4, abs=0.08)     # a disc of radius R adds R²/4


def test_barrel_distortion_moves_a_corner_point_inwards_by_k1():
    camera = CLEAN
    card = np.full((900, 1100, 3), 20, np.uint8)
    u_true, v_true = 130.0, 100.0                 # pixels from the image centre, near the corner
    x_mm, y_mm = u_true * camera.mm_per_px, v_true * camera.mm_per_px
    col, row = 549.5 + x_mm / 0.625, 449.5 + y_mm / 0.625
    yy, xx = np.mgrid[:900, :1100]
    card[(xx - col) ** 2 + (yy - row) ** 2 <= 4] = 250
    image = render_view(_card(card), Pose(0, 0, 0), camera=camera, lighting=FLAT,
                        rng=np.random.default_rng(0), optics=Optics(k1=-0.05)).astype(float)[..., 1]
    weights = np.clip(image - 30, 0, None)
    v, u = np.mgrid[:240, :320]
    u_seen = (weights * u).sum() / weights.sum() - 159.5
    v_seen = (weights * v).sum() / weights.sum() - 119.5
    r2 = (u_true ** 2 + v_true ** 2) / camera.focal_px ** 2
    assert u_seen == pytest.approx(u_true * (1 - 0.05 * r2), abs=0.3)
    assert v_seen == pytest.approx(v_true * (1 - 0.05 * r2), abs=0.3)
    assert u_seen < u_true - 1.5


def test_auto_exposure_walks_in_steps_within_its_limits():
    hard = HardConditions()
    optics = frame_optics(np.random.default_rng(3), 400, hard)
    steps = np.array([math.log2(o.exposure) / hard.exposure_step_ev for o in optics])
    assert np.allclose(steps, np.round(steps))
    assert np.abs(steps).max() <= hard.exposure_steps_max
    moves = np.abs(np.diff(np.round(steps)))
    assert moves.max() == 1 and 0.2 < moves.mean() < 0.4
    blur = np.array([o.motion_blur_px for o in optics])
    assert blur.min() >= 0 and blur.max() <= 3.0 and all(o.k1 == -0.05 for o in optics)


def test_sun_through_the_window_keeps_the_mean_and_sets_the_contrast():
    light = LightingModel(sun=(1.0, 1.0)).draw(np.random.default_rng(2))
    along = np.linspace(0, 20 * light.sun_period_m, 200_001)
    x = along * math.cos(light.sun_angle) + light.sun_phase_m * math.cos(light.sun_angle)
    y = along * math.sin(light.sun_angle) + light.sun_phase_m * math.sin(light.sun_angle)
    field = sunlit(light, x, y)
    assert field.mean() == pytest.approx(1.0, abs=0.01)
    assert field.max() / field.min() == pytest.approx(2.0, rel=1e-4)


def test_record_texture_dataset_with_hard_set(tmp_path):
    written = record_dataset(tmp_path, floor="ring_concrete", queries=10, offmap=4, hard=True)
    assert set(written) == {"survey", "queries", "hard", "offmap", "floor"}
    normal, hard = read_session(written["queries"]), read_session(written["hard"])
    assert len(normal) == len(hard) == 10 and hard.meta["set"] == "hard"
    assert normal.meta["within"] + normal.meta["between"] == 10
    assert len(hard.meta["optics"]) == 10
    assert len(read_session(written["survey"])) == 12       # 3 columns x 4 stops fit 1.2 m
    with pytest.raises(UserError, match="fixed size"):
        record_dataset(tmp_path / "x", floor="ring_concrete", plan=fitted_plan(2406, 2406, Camera())[0])
