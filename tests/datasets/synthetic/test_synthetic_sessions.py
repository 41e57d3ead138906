"""The simulated robot's sessions: survey truth, query geometry, off-map views, the written dataset."""

import cv2
import numpy as np
import pytest

from groundmap.cli._main import main
from groundmap.datasets import SurveyPlan, UserError, read_session
from groundmap.datasets.synthetic._camera import Camera, render_view
from groundmap.datasets.synthetic._dataset import dataset_floor, record_dataset
from groundmap.datasets.synthetic._geometry import floor_extent, survey_footprint, view_corners
from groundmap.datasets.synthetic._lighting import DayLight
from groundmap.datasets.synthetic._survey import (
    StopErrors,
    make_offmap_queries,
    make_queries,
    make_survey,
    offmap_poses,
    query_poses,
)
from support.images import content_shift

SMALL = SurveyPlan(columns=3, stops=4)
CAMERA = Camera()
QUIET = Camera(corner_illumination=1.0, electrons_at_white=1e12, read_noise_electrons=0.0)


@pytest.fixture(scope="module")
def small_floor():
    return dataset_floor(SMALL, CAMERA, seed=2)


@pytest.fixture(scope="module")
def survey(small_floor):
    return make_survey(small_floor, SMALL, seed=2)


def _inside(corners, box, tol=1e-9):
    return (corners[:, 0] >= box[0] - tol).all() and (corners[:, 0] <= box[2] + tol).all() \
        and (corners[:, 1] >= box[1] - tol).all() and (corners[:, 1] <= box[3] + tol).all()


def _overlaps(corners, box):
    """Separating-axis test of a convex quadrilateral against an axis-aligned box."""
    rect = np.array([(box[0], box[1]), (box[2], box[1]), (box[2], box[3]), (box[0], box[3])])
    for poly in (corners, rect):
        for i in range(4):
            edge = poly[(i + 1) % 4] - poly[i]
            axis = np.array([-edge[1], edge[0]])
            p, q = corners @ axis, rect @ axis
            if p.max() < q.min() or q.max() < p.min():
                return False
    return True


# ---------------------------------------------------------------- survey

def test_survey_records_nominal_poses_and_keeps_the_truth_in_meta(survey):
    errors = StopErrors()
    assert len(survey) == len(SMALL) and survey.role == "survey" and survey.mm_per_px == 1.25
    assert survey.meta["plan"] == SMALL.to_dict() and survey.meta["floor"] == "parquet" and survey.meta["seed"] == 2
    truth = np.array(survey.meta["true_poses"])
    for k, frame in enumerate(survey.frames):
        assert frame.index == k and frame.image.shape == (240, 320, 3) and frame.image.dtype == np.uint8
        assert frame.pose == SMALL.nominal_pose(k)
    shift_mm = (truth[:, :2] - survey.poses_array()[:, :2]) * 1000
    assert np.abs(shift_mm).max() <= errors.max_position_mm + 1e-9
    assert np.abs(np.degrees(truth[:, 2])).max() <= errors.max_yaw_deg + 1e-9
    assert shift_mm.std() > 0.5 and np.degrees(truth[:, 2]).std() > 0.05     # the errors are really there
    stamps = [f.stamp_ns for f in survey.frames]
    assert len(set(stamps)) == len(stamps)


def test_survey_frames_are_taken_at_the_true_pose(small_floor, survey):
    """Each frame's content is displaced from a view at the nominal pose by the planted error."""
    truth = np.array(survey.meta["true_poses"])
    for k in (0, 5, 11):
        nominal = SMALL.nominal_pose(k)
        reference = render_view(small_floor, nominal, camera=QUIET, lighting=DayLight(),
                                rng=np.random.default_rng(0))
        expected_px = (truth[k, :2] - (nominal.x_m, nominal.y_m)) * 1000 / 1.25
        np.testing.assert_allclose(content_shift(reference, survey.frames[k].image), expected_px, atol=0.35)


def test_survey_sittings_have_their_own_light(survey):
    assert survey.meta["sitting_of_column"] == [0, 1, 2]
    lights = survey.meta["lighting"]
    assert len(lights) == 3 and len({round(light["gain"], 9) for light in lights}) == 3


def test_survey_is_deterministic_from_the_seed(small_floor, survey):
    again = make_survey(small_floor, SMALL, seed=2)
    other = make_survey(small_floor, SMALL, seed=3)
    assert all(np.array_equal(a.image, b.image) for a, b in zip(survey.frames, again.frames))
    assert again.meta == survey.meta
    assert other.meta["true_poses"] != survey.meta["true_poses"]
    assert not np.array_equal(other.frames[0].image, survey.frames[0].image)


# ---------------------------------------------------------------- queries

def test_default_queries_split_153_within_and_36_between_and_stay_inside():
    plan = SurveyPlan()
    poses, scales = query_poses(plan, seed=0)
    assert len(poses) == 189 and len(scales) == 189
    centres = plan.column_centres_m()
    midlines = (centres[:-1] + centres[1:]) / 2
    xs = np.array([p.x_m for p in poses])
    to_column = np.abs(xs[:, None] - centres[None, :]).min(axis=1) * 1000
    to_midline = np.abs(xs[:, None] - midlines[None, :]).min(axis=1) * 1000
    inner = np.abs(xs[:153, None] - centres[None, 1:-1]).min(axis=1) * 1000 <= 15 + 1e-9
    assert (to_column[:153] < to_midline[:153]).all() and inner.sum() == 7 * 17
    assert (to_column[:153] <= 40).all()                    # outer columns: moved in to stay inside
    assert (to_midline[153:] <= 15 + 1e-9).all()
    assert sorted(np.bincount(np.abs(xs[153:, None] - midlines[None, :]).argmin(axis=1))) == [4] * 4 + [5] * 4
    footprint = survey_footprint(plan, CAMERA)
    for pose, scale in zip(poses, scales):
        assert _inside(view_corners(CAMERA, pose, scale), footprint)
    ys = np.array([p.y_m for p in poses[:17]])               # column 0: spread over the column's length
    room = footprint[3] - footprint[1] - 0.33                 # where a view's centre can be
    assert ys.max() - ys.min() > 0.8 * room and (np.diff(ys) > 0).all()


def test_query_rotation_and_scale_follow_the_configured_spread():
    plan = SurveyPlan()
    poses, scales = query_poses(plan, seed=1, rotation_deg=3.0, scale_pct=2.0)
    yaw = np.degrees([p.yaw for p in poses])
    assert yaw.std() == pytest.approx(3.0, rel=0.2) and np.abs(yaw).max() <= 9.0
    assert (scales - 1).std() == pytest.approx(0.02, rel=0.2)
    still, same = query_poses(plan, seed=1, rotation_deg=0.0, scale_pct=0.0)
    assert all(p.yaw == 0.0 for p in still) and (same == 1.0).all()


def test_offmap_views_never_overlap_the_survey_footprint():
    plan = SurveyPlan()
    origin, width_mm, height_mm = floor_extent(plan, CAMERA)
    floor_box = (origin[0], origin[1], origin[0] + width_mm / 1000, origin[1] + height_mm / 1000)
    poses, scales = offmap_poses(floor_box, plan, seed=0, count=100, rotation_deg=3.0, scale_pct=2.0)
    footprint = survey_footprint(plan, CAMERA)
    assert len(poses) == 100
    for pose, scale in zip(poses, scales):
        corners = view_corners(CAMERA, pose, scale)
        assert not _overlaps(corners, footprint) and _inside(corners, floor_box)
    xs, ys = np.array([p.x_m for p in poses]), np.array([p.y_m for p in poses])
    assert (xs > footprint[2]).any() and (ys > footprint[3]).any()    # both bands are used


def test_offmap_without_room_is_a_user_error():
    plan = SurveyPlan()
    with pytest.raises(UserError, match="no room"):
        offmap_poses(survey_footprint(plan, CAMERA), plan, seed=0, count=1)


def test_query_sessions_render_the_truth(small_floor):
    queries = make_queries(small_floor, SMALL, seed=2, between=4)
    assert len(queries) == len(SMALL) + 4 and queries.role == "queries"
    assert queries.meta["within"] == 12 and queries.meta["between"] == 4 and queries.meta["offmap"] is False
    assert len(queries.meta["true_scales"]) == 16
    again = make_queries(small_floor, SMALL, seed=2, between=4)
    assert all(np.array_equal(a.image, b.image) for a, b in zip(queries.frames, again.frames))
    offmap = make_offmap_queries(small_floor, SMALL, seed=2, count=3)
    assert len(offmap) == 3 and offmap.role == "queries" and offmap.meta["offmap"] is True
    # queries are another day: their light is none of the survey's
    survey = make_survey(small_floor, SMALL, seed=2)
    assert queries.meta["lighting"][0] not in survey.meta["lighting"]
    assert offmap.meta["lighting"] == queries.meta["lighting"]


def test_one_column_plan_has_no_queries_between_columns(small_floor):
    with pytest.raises(UserError, match="one column"):
        query_poses(SurveyPlan(columns=1, stops=3), seed=0, between=1)


# ---------------------------------------------------------------- dataset and CLI

def test_record_dataset_writes_readable_sessions_and_a_picture(tmp_path):
    plan = SurveyPlan(columns=2, stops=2)
    written = record_dataset(tmp_path, seed=4, offmap=3, plan=plan)
    assert set(written) == {"survey", "queries", "offmap", "floor"}
    survey, queries, offmap = (read_session(written[k]) for k in ("survey", "queries", "offmap"))
    assert (len(survey), len(queries), len(offmap)) == (4, 4 + 36, 3)
    assert (survey.role, queries.role, offmap.role) == ("survey", "queries", "queries")
    assert survey.meta["plan"] == plan.to_dict() and offmap.meta["offmap"] is True
    assert survey.mm_per_px == 1.25
    np.testing.assert_allclose(survey.poses_array()[:, :2], [[0, 0], [0, 0.14], [0.28, 0], [0.28, 0.14]])
    assert queries.frames[0].image.shape == (240, 320, 3)
    np.testing.assert_allclose([f.pose.x_m for f in queries.frames[:2]], 0.0, atol=0.05)   # column 0
    picture = cv2.imread(str(written["floor"]))
    assert picture is not None and picture.shape[0] > 300 and picture.shape[1] > 300


def test_cli_records_and_reports(tmp_path, capsys):
    out = tmp_path / "ds"
    assert main(["record", "synthetic", "--out", str(out), "--columns", "2", "--stops", "2", "--offmap", "0",
                 "--floor", "laminate", "--format", "png"]) == 0
    printed = capsys.readouterr().out
    assert "survey.mcap" in printed and "queries.mcap" in printed and "offmap" not in printed
    assert read_session(out / "survey.mcap").meta["floor"] == "laminate"
    for bad in (["--sittings", "0", "--columns", "2"], ["--floor", "marble"]):
        assert main(["record", "synthetic", "--out", str(tmp_path / "other"), *bad]) == 2
    # An earlier run's files are kept unless --force, and nothing is rendered before that is checked.
    before = (out / "survey.mcap").read_bytes()
    assert main(["record", "synthetic", "--out", str(out), "--columns", "2", "--stops", "2"]) == 2
    assert "survey.mcap" in capsys.readouterr().err and (out / "survey.mcap").read_bytes() == before


def test_a_set_recorded_again_with_force_leaves_no_file_of_the_earlier_set(tmp_path, capsys):
    out = tmp_path / "set"
    small = ["record", "synthetic", "--columns", "2", "--stops", "2", "--queries", "2", "--out", str(out), "--quiet"]
    assert main([*small, "--offmap", "2"]) == 0 and (out / "offmap.mcap").exists()
    (out / "survey.mcap").unlink()
    (out / "queries.mcap").unlink()
    assert main([*small, "--offmap", "0"]) == 2                  # the earlier off-map set alone still needs --force
    assert "already holds offmap.mcap" in capsys.readouterr().err
    assert main([*small, "--offmap", "0", "--force"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["floor.png", "queries.mcap", "survey.mcap"]
    assert "removed the earlier recording's offmap.mcap" in capsys.readouterr().err
