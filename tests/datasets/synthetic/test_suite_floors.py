"""The suite's floors and query sets: texture floors at their scale, fitted plans, the hard set's physics."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from groundmap.datasets import read_session
from groundmap.datasets._session import Pose
from groundmap.datasets.synthetic import Camera, DayLight, Floor, render_floor, render_view
from groundmap.datasets.synthetic._dataset import fitted_floor, record_dataset
from groundmap.datasets.synthetic._geometry import fitted_plan, survey_footprint, view_corners
from groundmap.datasets.synthetic._hard import HardConditions, frame_optics
from groundmap.datasets.synthetic._lighting import LightingModel, sunlit
from groundmap.datasets.synthetic._optics import Optics
from groundmap.datasets.synthetic._survey import offmap_poses, query_poses
from groundmap.datasets.synthetic._textured import TEXTURE_MM_PER_PX, TEXTURES, load_texture, texture_size_mm
from groundmap.errors import UserError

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


# ------------------------------------------------ the plank deck, the stone, held-out off-map floors

def _gray(image: np.ndarray, mm_per_px: float, to_mm_per_px: float = 1.25) -> np.ndarray:
    """The floor's gray at the camera's pixel size (area average)."""
    g = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).astype(np.float32)
    factor = mm_per_px / to_mm_per_px
    return cv2.resize(g, None, fx=factor, fy=factor, interpolation=cv2.INTER_AREA)


def _another_day(view: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The same floor seen again: a light gradient, a little blur, sensor noise."""
    ramp = np.linspace(0.85, 1.1, view.shape[1], dtype=np.float32)[None, :]
    return (cv2.GaussianBlur(view * ramp, (0, 0), 0.8) + rng.normal(0, 4, view.shape)).astype(np.float32)


def _ncc(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.corrcoef(a.ravel(), b.ravel())[0, 1])


def test_plank_deck_has_gaps_and_butt_joints_where_its_layout_says():
    deck = render_floor("plank_deck", width_mm=2600, height_mm=700, seed=3)
    layout, g = deck.layout, cv2.cvtColor(deck.image, cv2.COLOR_BGR2GRAY).astype(np.float32)
    assert layout.length == 1200.0 and layout.width == 140.0 and np.allclose(layout.angle, 0.0)
    rows, cols = g.shape

    def at(x_mm, y_mm):
        return float(g[int(round(y_mm / deck.mm_per_px)), int(round(x_mm / deck.mm_per_px))])

    gaps, butts, inside = [], [], []
    for i in range(len(layout)):
        x0, x1 = layout.cx[i] - 600.0, layout.cx[i] + 600.0
        y0 = layout.cy[i] - 70.0
        if x0 < 20 or x1 > cols * deck.mm_per_px - 20 or y0 < 20 or y0 + 140 > rows * deck.mm_per_px - 20:
            continue
        for x in np.linspace(x0 + 100, x1 - 100, 9):         # the long edge: the gap to the next row
            gaps.append(at(x, y0) / at(x, y0 + 20))
            inside.append(at(x, y0 + 20) / at(x, y0 + 50))
        for y in np.linspace(y0 + 30, y0 + 110, 5):          # the board's end: a butt joint
            butts.append(at(x0, y) / at(x0 + 20, y))
    assert len(gaps) >= 18 and len(butts) >= 10
    assert np.median(gaps) < 0.5 and np.median(butts) < 0.5     # a 5 mm dark gap where the layout has one
    assert 0.85 < np.median(inside) < 1.15                       # and none inside the board
    # boards of one length in rows, the butt joints of neighbouring rows apart
    ends = {round(y): sorted(np.mod(layout.cx[layout.cy == y] - 600.0, 1200.0)) for y in np.unique(layout.cy)}
    starts = [ends[k][0] for k in sorted(ends)]
    offsets = np.abs((np.diff(starts) + 600.0) % 1200.0 - 600.0)
    assert offsets.min() >= 300.0 - 1e-6


def test_plank_deck_looks_alike_under_a_half_turn_at_a_views_scale():
    """A half-turned view scores with the thesis's orientation features nearly as a true match somewhere on the
    deck (the grain runs along every board, the gaps are evenly spaced); not so on terrazzo."""
    from groundmap.methods.core._features import i20_ratio
    from groundmap.methods.core._scores import schwartz_scores

    rng = np.random.default_rng(0)
    for kind, alike in (("plank_deck", True), ("terrazzo", False)):
        floor = render_floor(kind, width_mm=1000, height_mm=800, seed=3)
        g = _gray(floor.image, floor.mm_per_px)
        features = i20_ratio(g)
        for _ in range(3):
            y, x = int(rng.integers(0, g.shape[0] - 120)), int(rng.integers(0, g.shape[1] - 160))
            view = _another_day(g[y:y + 120, x:x + 160], rng)
            true = schwartz_scores(features, i20_ratio(view))[y, x]
            turned = schwartz_scores(features, i20_ratio(np.ascontiguousarray(view[::-1, ::-1]))).max()
            assert true > 0.85
            if alike:
                assert turned > 0.9 * true             # within a tenth of the true match (terrazzo: 0.2)
            else:
                assert turned < 0.3 * true


def test_stone_repeats_in_part_where_it_was_stamped_and_holds_no_copy():
    """A clone-brush stroke's target shows its source: above chance, below the place seen again."""
    from groundmap.datasets.synthetic._stone import render_stone

    mm_per_px, h, w = 0.625, 120, 160
    image, stamps = render_stone((1600, 1600), mm_per_px, np.random.default_rng([5, 4]))
    other, _ = render_stone((1600, 1600), mm_per_px, np.random.default_rng([6, 4]))
    g, unrelated = _gray(image, mm_per_px), _gray(other, mm_per_px)
    rng = np.random.default_rng(1)

    def patch(corner, radius_px):
        cy, cx = ((c + radius_px) * mm_per_px / 1.25 for c in corner)      # the disc's centre, camera pixels
        y0, x0 = int(round(cy - h / 2)), int(round(cx - w / 2))
        inside = 0 <= y0 and 0 <= x0 and y0 + h <= g.shape[0] and x0 + w <= g.shape[1]
        return g[y0:y0 + h, x0:x0 + w] if inside else None

    strong = 0
    for stamp in stamps:
        target, source = patch(stamp.target, stamp.radius_px), patch(stamp.source, stamp.radius_px)
        if target is None or source is None:
            continue
        repeat = _ncc(target, source)
        true = _ncc(target, _another_day(target, rng))
        chance = float(cv2.matchTemplate(unrelated, target, cv2.TM_CCOEFF_NORMED).max())
        assert repeat < 0.8 * true                         # never a copy of the view
        if stamp.radius_px * mm_per_px >= 80 and stamp.opacity >= 0.6:
            strong += 1
            assert repeat > chance + 0.1                   # but more than chance
    assert strong >= 3


def test_offmap_views_of_a_held_out_floor_score_against_the_map_like_chance():
    """The stone's clone stamps carry its texture across the survey's edge: in one rendering, some views off
    the map find part of themselves in it. The second photograph beyond the survey holds none of the map:
    its views score against the map as views of an unrelated slab do."""
    import dataclasses

    from groundmap.bench._copies import TruthFloor, best_copy_ncc
    from groundmap.datasets.synthetic._held_out import second_photograph

    camera, side_mm, mm_per_px = Camera(), 1300.0, 1.25     # coarser than a recording: judged at 2.5 mm/px

    def rendered(seed):
        return render_floor("stone", width_mm=side_mm, height_mm=side_mm, mm_per_px=mm_per_px, seed=seed)

    plan, (edge_x, edge_y) = fitted_plan(side_mm, side_mm, camera)      # placed as a recording places it
    first = dataclasses.replace(rendered(0), x0_m=edge_x + mm_per_px / 2000, y0_m=edge_y + mm_per_px / 2000)
    truth = second_photograph(first, plan, camera)
    x0, y0, x1, y1 = survey_footprint(plan, camera)
    poses, _ = offmap_poses(truth.extent_m(), plan, seed=0, count=30, camera=camera)
    beyond = (np.arange(truth.image.shape[0]) * mm_per_px / 1000 + truth.y0_m > y1 + 0.012)[:, None, None]

    def scores(image):
        """Best detail correlation of each off-map view with the mapped area (the survey's footprint)."""
        floor = TruthFloor(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), mm_per_px, truth.x0_m, truth.y0_m)
        floor = floor.at_scale(2.5)
        mask = np.zeros(floor.gray.shape, np.uint8)
        (c0, r0), (c1, r1) = np.round(floor.to_pixel(np.array([[x0, y0], [x1, y1]]))).astype(int)
        mask[r0:r1, c0:c1] = 1
        return np.array([best_copy_ncc(floor, mask, np.array([p.x_m, p.y_m]), (60, 80)) for p in poses])

    held_out = scores(truth.image)
    one_rendering = scores(first.image)
    chance = scores(np.where(beyond, rendered(99).image, truth.image))
    assert np.isfinite(held_out).all() and chance.max() < 0.2
    assert (one_rendering > chance.max() + 0.1).any()      # partial repeats across the edge of one rendering
    assert held_out.max() <= chance.max() + 0.03 and np.median(held_out) <= np.median(chance) + 0.01
