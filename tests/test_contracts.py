"""The shared contracts: poses, plans, estimates, map files."""

import math

import numpy as np
import pytest

from groundmap.datasets import Pose, SurveyPlan, UserError, pixel_to_floor
from groundmap.datasets._session import quaternion_to_yaw, yaw_to_quaternion
from groundmap.methods import Estimate, GroundMap
from groundmap.methods._map import fit_similarity


def test_pixel_to_floor_centre_and_axes():
    pose = Pose(1.0, 2.0, 0.0)
    assert pixel_to_floor(pose, 159.5, 119.5, 320, 240, 1.25) == pytest.approx((1.0, 2.0))
    x, y = pixel_to_floor(pose, 159.5 + 8, 119.5, 320, 240, 1.25)
    assert (x, y) == pytest.approx((1.01, 2.0))
    rotated = Pose(1.0, 2.0, math.pi / 2)
    assert pixel_to_floor(rotated, 159.5 + 8, 119.5, 320, 240, 1.25) == pytest.approx((1.0, 2.01))


@pytest.mark.parametrize("yaw", [-3.0, -0.01, 0.0, 0.7, 3.1])
def test_quaternion_round_trip(yaw):
    assert quaternion_to_yaw(*yaw_to_quaternion(yaw)) == pytest.approx(yaw)


def test_plan_column_by_column():
    plan = SurveyPlan()
    assert len(plan) == 153
    assert plan.grid_position(17) == (1, 0)
    assert plan.nominal_pose(18) == Pose(0.28, 0.14, 0.0)
    with pytest.raises(UserError):
        SurveyPlan.from_dict({"columns": 9, "colums": 3})


def test_estimate_refuses_nan():
    with pytest.raises(ValueError):
        Estimate(float("nan"), 0.0)
    assert not Estimate.not_located(float("nan")).located


def test_fit_similarity_recovers_planted_transform():
    rng = np.random.default_rng(0)
    src = rng.uniform(0, 2000, (50, 2))
    theta, scale, t = 0.02, 0.00125, np.array([0.3, -0.2])
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    dst = scale * src @ rot.T + t
    m = fit_similarity(src, dst)
    np.testing.assert_allclose(m[:, :2], scale * rot, atol=1e-9)
    np.testing.assert_allclose(m[:, 2], t, atol=1e-9)


def _tiny_map():
    rng = np.random.default_rng(1)
    placements = np.array([[100.0, 100.0, 0.0], [300.0, 100.0, 0.0], [100.0, 300.0, 0.0]])
    poses = np.array([[0.0, 0.0, 0.0], [0.25, 0.0, 0.0], [0.0, 0.25, 0.0]])
    return GroundMap(features=rng.random((400, 400), dtype=np.float32),
                     gray=rng.integers(0, 255, (400, 400), dtype=np.uint8),
                     placements=placements, frame_poses=poses, frame_size=(240, 320),
                     mm_per_px=1.25, method="demo", config={"a": 1},
                     extras={"kp": np.arange(6.0).reshape(3, 2)}, meta={"build_s": 1.5})


def test_map_save_load_round_trip(tmp_path):
    gmap = _tiny_map()
    gmap.save(tmp_path / "m.gmap")
    back = GroundMap.load(tmp_path / "m.gmap")
    np.testing.assert_array_equal(back.features, gmap.features)
    np.testing.assert_array_equal(back.extras["kp"], gmap.extras["kp"])
    assert back.config == {"a": 1} and back.meta == {"build_s": 1.5}
    assert back.to_floor(300.0, 300.0) == pytest.approx((0.25, 0.25))


@pytest.mark.parametrize("content", [b"", b"not a zip at all", None])
def test_map_load_refuses_foreign_or_truncated(tmp_path, content):
    path = tmp_path / "bad.gmap"
    if content is None:
        _tiny_map().save(path)
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    else:
        path.write_bytes(content)
    with pytest.raises(UserError, match="bad.gmap"):
        GroundMap.load(path)


def test_full_disk_keeps_old_map_whole(tmp_path, monkeypatch):
    import errno
    import zipfile

    path = tmp_path / "m.gmap"
    _tiny_map().save(path)
    before = path.read_bytes()

    def no_space(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(zipfile.ZipFile, "writestr", no_space)
    with pytest.raises(UserError, match="disk is full"):
        _tiny_map().save(path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["m.gmap"]


def test_unwritable_folder_is_a_user_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(UserError, match="cannot write"):
        _tiny_map().save(blocker / "sub" / "m.gmap")


def test_estimate_verdict_and_located_agree():
    from groundmap.methods._estimate import VERDICTS
    # only a rule (a verdict) or an explicit claim says located: an answer built without either is not
    assert Estimate(1.0, 2.0).verdict == "not_found" and Estimate(1.0, 2.0, located=True).verdict == "located"
    assert Estimate(1.0, 2.0, located=False).verdict == "not_found"
    edge = Estimate(3.0, 4.0, 0.1, 0.7, verdict="window_edge", reason="at the edge", chance=0.5)
    assert not edge.located and (edge.x_px, edge.y_px, edge.score) == (3.0, 4.0, 0.7)
    assert edge.to_dict()["verdict"] == "window_edge" and edge.to_dict()["reason"] == "at the edge"
    two = edge.decided("ambiguous", "2 places match", 0.001)
    assert two.verdict == "ambiguous" and not two.located and two.x_px == 3.0
    assert edge.decided("located", "stands out", 1e-6).located
    assert set(VERDICTS) == {"located", "ambiguous", "not_found", "window_edge"}
    with pytest.raises(ValueError):
        Estimate(0.0, 0.0, located=True, verdict="ambiguous")
    with pytest.raises(ValueError):
        Estimate(0.0, 0.0, verdict="maybe")
    with pytest.raises(ValueError):
        Estimate(0.0, 0.0, chance=1.5)
