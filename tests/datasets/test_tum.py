"""TUM trajectories: read and write ``timestamp tx ty tz qx qy qz qw`` lines without losing a nanosecond."""

import math

import pytest

from groundmap.datasets import UserError
from groundmap.datasets._session import Pose
from groundmap.datasets._tum import format_stamp, parse_stamp_ns, read_tum, write_tum


def test_written_poses_read_back_exactly(tmp_path):
    poses = [(1_767_607_200_123_456_789, Pose(0.5, -1.25, 0.3)), (1_767_607_200_156_789_012, Pose(2.0, 3.0, -3.1)),
             (5, Pose(0.0, 0.0, math.pi - 1e-6))]
    path = write_tum(tmp_path / "t.txt", poses, comment="groundmap track\nsecond line")
    text = path.read_text().splitlines()
    assert text[:3] == ["# groundmap track", "# second line", "# timestamp tx ty tz qx qy qz qw"]
    assert text[3].split()[0] == "1767607200.123456789" and len(text[3].split()) == 8
    back = read_tum(path)
    assert [s for s, _ in back] == [s for s, _ in poses]
    for (_, got), (_, want) in zip(back, poses):
        assert got.x_m == pytest.approx(want.x_m, abs=1e-9) and got.y_m == pytest.approx(want.y_m, abs=1e-9)
        assert got.yaw == pytest.approx(want.yaw, abs=1e-8)


def test_reads_other_writers_lines_and_keeps_the_yaw_of_a_tilted_quaternion(tmp_path):
    # TUM RGB-D style: 4 decimals, a comment, a blank line; a 90° yaw about +z with a little roll
    roll, yaw = 0.05, math.pi / 2
    cr, sr, cy, sy = math.cos(roll / 2), math.sin(roll / 2), math.cos(yaw / 2), math.sin(yaw / 2)
    qx, qy, qz, qw = sr * cy, sr * sy, cr * sy, cr * cy          # yaw then roll (z-y-x order)
    path = tmp_path / "groundtruth.txt"
    path.write_text(f"# ground truth\n\n1305031102.1753 1.3405 0.6266 1.6575 {qx} {qy} {qz} {qw}\n"
                    "1305031102.2 1 2 3 0 0 0 1\n")
    (s0, p0), (s1, p1) = read_tum(path)
    assert s0 == 1_305_031_102_175_300_000 and s1 == 1_305_031_102_200_000_000
    assert (p0.x_m, p0.y_m) == (1.3405, 0.6266) and p0.yaw == pytest.approx(yaw, abs=1e-9)
    assert p1.yaw == 0.0


@pytest.mark.parametrize("line, why", [("1 2 3", "3 fields"), ("a b c d e f g h", "not 8 numbers"),
                                       ("1 0 0 0 0 0 0 0", "quaternion is zero")])
def test_bad_lines_name_the_file_and_line(tmp_path, line, why):
    path = tmp_path / "bad.txt"
    path.write_text("# header\n" + line + "\n")
    with pytest.raises(UserError, match=rf"bad.txt:2: .*{why}"):
        read_tum(path)


def test_missing_file_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match="cannot read"):
        read_tum(tmp_path / "none.txt")


def test_stamps_round_trip_through_text():
    for ns in (0, 1, 999_999_999, 1_767_607_200_000_000_001, -1_500_000_000):
        assert parse_stamp_ns(format_stamp(ns)) == ns
    assert parse_stamp_ns("12.3456789995") == 12_345_679_000 and parse_stamp_ns("1e3") == 10**12
