"""Synthetic floors and the simulated camera: geometry, nuisances, floor statistics."""

import math

import cv2
import numpy as np
import pytest

from groundmap.datasets import Pose, UserError, pixel_to_floor
from groundmap.datasets.synthetic._camera import Camera, render_view
from groundmap.datasets.synthetic._floors import FLOOR_KINDS, Floor, render_floor
from groundmap.datasets.synthetic._layouts import rasterize
from groundmap.datasets.synthetic._lighting import DayLight, LightingModel
from support.images import content_shift, gray

QUIET = Camera(corner_illumination=1.0, electrons_at_white=1e12, read_noise_electrons=0.0)
NEUTRAL = DayLight()


@pytest.fixture(scope="module")
def parquet():
    return render_floor("parquet", width_mm=700, height_mm=600, seed=1)


@pytest.fixture(scope="module")
def large_parquet():
    """Big enough to hold a dozen whole herringbone planks."""
    return render_floor("parquet", width_mm=1300, height_mm=1100, seed=7)


def flat_floor(value: int = 180) -> Floor:
    return Floor(np.full((960, 1120, 3), value, np.uint8), 0.625, 0.0, 0.0, "flat", 0)


def linear(image: np.ndarray) -> np.ndarray:
    return (image.astype(np.float64) / 255.0) ** 2.2


# ---------------------------------------------------------------- geometry

@pytest.mark.parametrize("delta_mm", [(12.5, -7.5), (3.1, 4.4), (-5.7, 1.1)])
def test_view_shifted_by_delta_moves_content_by_delta_over_pixel_size(parquet, delta_mm):
    rng = np.random.default_rng(0)
    base = Pose(0.35, 0.30, 0.0)
    a = render_view(parquet, base, camera=QUIET, lighting=NEUTRAL, rng=rng)
    moved = Pose(base.x_m + delta_mm[0] / 1000, base.y_m + delta_mm[1] / 1000, 0.0)
    b = render_view(parquet, moved, camera=QUIET, lighting=NEUTRAL, rng=rng)
    # b's centre sits at +delta on the floor, so b's content is found at +delta/1.25 px in a
    np.testing.assert_allclose(content_shift(a, b), np.array(delta_mm) / 1.25, atol=0.05)


@pytest.mark.parametrize("yaw_deg, scale", [(0.0, 1.0), (30.0, 1.0), (-2.0, 1.03), (90.0, 0.98)])
def test_view_follows_the_design_pose_convention(parquet, yaw_deg, scale):
    """Sample the floor independently with datasets.pixel_to_floor and compare."""
    pose = Pose(0.34, 0.31, math.radians(yaw_deg))
    view = render_view(parquet, pose, camera=QUIET, lighting=NEUTRAL, rng=np.random.default_rng(0),
                       scale=scale)
    u, v = np.meshgrid(np.arange(320, dtype=np.float64), np.arange(240, dtype=np.float64))
    x, y = pixel_to_floor(pose, u, v, 320, 240, 1.25 * scale)
    col, row = parquet.to_pixel(x, y)
    blurred = cv2.GaussianBlur(gray(parquet.image), (0, 0), 1.2)
    expected = cv2.remap(blurred, col.astype(np.float32), row.astype(np.float32), cv2.INTER_LINEAR)
    r = np.corrcoef(gray(view)[10:-10, 10:-10].ravel(), expected[10:-10, 10:-10].ravel())[0, 1]
    assert r > 0.97
    # and a wrong convention (the image mirrored) would not match
    mirrored = np.corrcoef(gray(view)[10:-10, 10:-10].ravel(), expected[:, ::-1][10:-10, 10:-10].ravel())
    assert mirrored[0, 1] < 0.5


def test_view_beyond_the_floor_is_refused(parquet):
    with pytest.raises(ValueError, match="beyond the floor"):
        render_view(parquet, Pose(0.05, 0.3, 0.0), camera=QUIET, lighting=NEUTRAL, rng=np.random.default_rng(0))


# ---------------------------------------------------------------- nuisances

@pytest.mark.parametrize("corner", [0.4, 0.7])
def test_vignetting_darkens_corners_by_the_configured_ratio(corner):
    camera = Camera(corner_illumination=corner, electrons_at_white=1e12, read_noise_electrons=0.0)
    view = linear(render_view(flat_floor(), Pose(0.35, 0.3), camera=camera, lighting=NEUTRAL,
                              rng=np.random.default_rng(0)))
    centre = view[118:122, 158:162].mean()
    for r, c in [(0, 0), (0, -1), (-1, 0), (-1, -1)]:
        assert view[r, c].mean() / centre == pytest.approx(corner, rel=0.03)


def test_day_light_gain_gradient_and_flare_act_on_linear_light():
    floor_value = linear(np.array([180]))[0]
    light = DayLight(gain=1.3, flare=0.02, gradient=0.4, gradient_angle=0.0)
    view = linear(render_view(flat_floor(), Pose(0.35, 0.3), camera=QUIET, lighting=light,
                              rng=np.random.default_rng(0))).mean(axis=(0, 2))
    for u in (0, 159.5, 319):
        expected = floor_value * 1.3 * (1 + 0.4 * (u - 159.5) / 320) + 0.02
        assert np.interp(u, np.arange(320), view) == pytest.approx(expected, rel=0.02)
    # the gradient is fixed to the camera: it points along +v when the angle is 90°
    down = linear(render_view(flat_floor(), Pose(0.35, 0.3), camera=QUIET,
                              lighting=DayLight(gradient=0.4, gradient_angle=math.pi / 2),
                              rng=np.random.default_rng(0))).mean(axis=(1, 2))
    assert down[-1] / down[0] == pytest.approx((1 + 0.2 * 239 / 240) / (1 - 0.2 * 239 / 240), rel=0.03)


def test_room_gradient_is_fixed_to_the_floor():
    light = DayLight(room_gradient=0.3, room_angle=0.0, room_centre_m=(0.35, 0.3), room_size_m=2.5)
    means = [linear(render_view(flat_floor(), Pose(x, 0.3), camera=QUIET, lighting=light,
                                rng=np.random.default_rng(0))).mean() for x in (0.32, 0.38)]
    assert means[1] / means[0] == pytest.approx((1 + 0.3 * 0.03 / 2.5) / (1 - 0.3 * 0.03 / 2.5), rel=0.002)


def test_sensor_noise_follows_shot_and_read_noise():
    camera = Camera(corner_illumination=1.0)
    view = render_view(flat_floor(128), Pose(0.35, 0.3), camera=camera, lighting=NEUTRAL,
                       rng=np.random.default_rng(3)).astype(np.float64)
    signal = (128 / 255) ** 2.2
    sigma_linear = math.sqrt(signal * camera.electrons_at_white + camera.read_noise_electrons ** 2) \
        / camera.electrons_at_white
    slope = 255 / 2.2 * signal ** (1 / 2.2 - 1)              # d(8-bit value)/d(linear)
    expected = math.hypot(sigma_linear * slope, 1 / math.sqrt(12))   # plus rounding to 8 bits
    assert view.std() == pytest.approx(expected, rel=0.1)


def test_flicker_changes_the_gain_of_each_frame():
    light = DayLight(flicker=0.05)
    rng = np.random.default_rng(4)
    logs = [math.log(linear(render_view(flat_floor(), Pose(0.35, 0.3), camera=QUIET, lighting=light,
                                        rng=rng)).mean()) for _ in range(40)]
    assert np.std(logs) == pytest.approx(0.05, rel=0.3)


def test_lighting_model_draws_days_within_its_ranges():
    model = LightingModel()
    days = [model.draw(np.random.default_rng(s)) for s in range(50)]
    gains = np.log([d.gain for d in days])
    assert 0.25 < gains.std() < 0.5 and np.abs(gains).max() <= 2 * model.gain_log_sigma + 1e-9
    assert all(model.gradient[0] <= d.gradient <= model.gradient[1] for d in days)
    assert all(model.flare[0] <= d.flare <= model.flare[1] for d in days)
    assert len({round(d.gradient_angle, 6) for d in days}) == 50
    off = LightingModel(gain_log_sigma=0, flare=(0, 0), gradient=(0, 0), room_gradient=(0, 0),
                        temperature_sigma=0, tint_sigma=0, flicker=0).draw(np.random.default_rng(0))
    assert (off.gain, off.flare, off.gradient, off.room_gradient, off.white_balance) == (1, 0, 0, 0, (1, 1, 1))


# ---------------------------------------------------------------- floors

def test_floor_kinds_render_deterministically_from_the_seed():
    for kind in FLOOR_KINDS:
        a = render_floor(kind, width_mm=400, height_mm=300, seed=5)
        b = render_floor(kind, width_mm=400, height_mm=300, seed=5)
        c = render_floor(kind, width_mm=400, height_mm=300, seed=6)
        assert a.image.shape == (480, 640, 3) and a.image.dtype == np.uint8
        assert np.array_equal(a.image, b.image)
        assert not np.array_equal(a.image, c.image)


def test_unknown_floor_kind_is_a_user_error():
    with pytest.raises(UserError, match="parquet"):
        render_floor("marble", width_mm=100, height_mm=100)


def _interior_planks(floor: Floor):
    layout = floor.layout
    corners = layout.corners() / floor.mm_per_px
    rows, cols = floor.image.shape[:2]
    inside = ((corners[..., 0].min(1) > 2) & (corners[..., 1].min(1) > 2)
              & (corners[..., 0].max(1) < cols - 3) & (corners[..., 1].max(1) < rows - 3))
    return np.flatnonzero(inside)


def test_parquet_has_dark_joints_between_planks(large_parquet):
    parquet = large_parquet
    layout, g = parquet.layout, gray(parquet.image)
    ratios = []
    for i in _interior_planks(parquet):
        c, s = math.cos(layout.angle[i]), math.sin(layout.angle[i])
        for t in np.linspace(-0.4, 0.4, 9) * layout.length:
            # a point on the long edge and one 5 mm inside the plank
            on_edge = np.array([layout.cx[i] + t * c - layout.width / 2 * -s,
                                layout.cy[i] + t * s - layout.width / 2 * c])
            inward = on_edge + 5.0 * np.array([-s, c])
            (ec, er), (ic, ir) = np.round(on_edge / parquet.mm_per_px).astype(int), \
                np.round(inward / parquet.mm_per_px).astype(int)
            ratios.append(g[er, ec] / g[ir, ic])
    assert len(ratios) > 50
    assert np.median(ratios) < 0.7


def test_parquet_grain_runs_along_each_plank(large_parquet):
    """The structure tensor of a plank's interior points across the grain, i.e. across the plank."""
    parquet = large_parquet
    g = gray(parquet.image)
    gx, gy = cv2.Sobel(g, cv2.CV_32F, 1, 0), cv2.Sobel(g, cv2.CV_32F, 0, 1)
    labels = rasterize(parquet.layout, g.shape, parquet.mm_per_px)
    interior = cv2.erode((labels >= 0).astype(np.uint8), np.ones((9, 9), np.uint8))
    errors, coherences = [], []
    for i in _interior_planks(parquet):
        mask = (labels == i) & (interior > 0)
        mask = cv2.erode(mask.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
        jxx, jyy, jxy = (gx[mask] ** 2).sum(), (gy[mask] ** 2).sum(), (gx[mask] * gy[mask]).sum()
        gradient_angle = 0.5 * math.atan2(2 * jxy, jxx - jyy)
        grain = gradient_angle + math.pi / 2
        diff = (grain - parquet.layout.angle[i] + math.pi / 2) % math.pi - math.pi / 2
        errors.append(abs(math.degrees(diff)))
        coherences.append(math.hypot(jxx - jyy, 2 * jxy) / (jxx + jyy))
    assert len(errors) >= 8
    assert np.median(errors) < 5 and np.mean(np.array(errors) < 10) >= 0.9
    assert np.median(coherences) > 0.6


def test_parquet_planks_differ_in_tone_and_carry_rich_texture(large_parquet):
    parquet = large_parquet
    labels = rasterize(parquet.layout, parquet.image.shape[:2], parquet.mm_per_px)
    g = gray(parquet.image)
    means = [g[labels == i].mean() for i in _interior_planks(parquet)]
    assert np.std(means) > 6                           # boards of their own tone
    view = gray(render_view(parquet, Pose(0.6, 0.5), camera=QUIET, lighting=NEUTRAL,
                            rng=np.random.default_rng(0)))
    detail = view - cv2.GaussianBlur(view, (0, 0), 4.0)
    assert detail.std() > 4                             # grain at the camera's scale, not a smooth gradient


def test_laminate_is_lower_contrast_boards_along_x():
    laminate = render_floor("laminate", width_mm=1400, height_mm=600, seed=2)
    parquet = render_floor("parquet", width_mm=1400, height_mm=600, seed=2)
    assert np.allclose(laminate.layout.angle, 0.0)
    assert laminate.layout.length == 1285.0 and laminate.layout.width == 192.0

    def within_board_contrast(floor):
        g = gray(floor.image)
        return (g - cv2.GaussianBlur(g, (0, 0), 8.0)).std() / g.mean()

    assert within_board_contrast(laminate) < 0.6 * within_board_contrast(parquet)


@pytest.mark.parametrize("kind", FLOOR_KINDS)
def test_a_floor_rendered_in_strips_is_the_floor_rendered_whole(kind, monkeypatch):
    """Large floors are rendered a strip of rows at a time; the pixels must not depend on the strips."""
    from groundmap.datasets.synthetic import _floors as floors

    whole = render_floor(kind, width_mm=900, height_mm=800, seed=4)
    monkeypatch.setattr(floors, "STRIP_ROWS", 97)     # cuts many planks, at odd rows
    strips = render_floor(kind, width_mm=900, height_mm=800, seed=4)
    assert np.array_equal(whole.image, strips.image)
