"""Pose files: round trips, agreement with evo's readers, and one-line errors naming file:line."""
import numpy as np
import pytest
from evo.tools import file_interface

from epigraph_vo.evaluation import (TrajectoryFileError, check_same_length, detect_format,
                                    load_trajectory, read_kitti, read_tum, write_kitti, write_tum)
from epigraph_vo.geometry import make_pose, so3_exp

KITTI_LINE = "1 0 0 0 0 1 0 0 0 0 1 0"


def poses(n=8, seed=0):
    rng = np.random.default_rng(seed)
    return np.stack([make_pose(so3_exp(rng.normal(size=3)), rng.normal(0, 5, 3)) for _ in range(n)])


def test_kitti_round_trip_and_evo_reads_it(tmp_path):
    T = poses()
    write_kitti(tmp_path / "p.kitti", T)
    np.testing.assert_allclose(read_kitti(tmp_path / "p.kitti"), T, atol=1e-11)
    evo_path = file_interface.read_kitti_poses_file(str(tmp_path / "p.kitti"))
    np.testing.assert_allclose(np.stack(evo_path.poses_se3), T, atol=1e-11)
    assert list(tmp_path.iterdir()) == [tmp_path / "p.kitti"]  # no temporary left behind


def test_tum_round_trip_and_evo_reads_it(tmp_path):
    T, stamps = poses(), 100.0 + 0.1 * np.arange(8)
    write_tum(tmp_path / "p.tum", stamps, T)
    got_stamps, got = read_tum(tmp_path / "p.tum")
    np.testing.assert_allclose(got_stamps, stamps, atol=1e-9)
    np.testing.assert_allclose(got, T, atol=1e-10)
    evo_traj = file_interface.read_tum_trajectory_file(str(tmp_path / "p.tum"))
    np.testing.assert_allclose(np.stack(evo_traj.poses_se3), T, atol=1e-10)
    np.testing.assert_allclose(evo_traj.timestamps, stamps, atol=1e-9)


def test_format_detection_comments_and_line_numbers(tmp_path):
    f = tmp_path / "p.txt"
    f.write_text(f"# a comment\n\n{KITTI_LINE}\n{KITTI_LINE}\n")
    assert detect_format(f) == "kitti"
    traj = load_trajectory(f)
    assert traj.fmt == "kitti" and list(traj.lines) == [3, 4] and traj.stamps is None
    f.write_text("# stamp tx ty tz qx qy qz qw\n0.0 1 2 3 0 0 0 1\n")
    assert detect_format(f) == "tum"


NAN_LINE = KITTI_LINE.replace("1", "nan", 1)


@pytest.mark.parametrize("text, fmt, message", [
    (f"{KITTI_LINE}\n1 0 0 0 0 1 0\n", "kitti", r"p:2: expected 12 numbers \(KITTI 3x4 .*got 7"),
    (f"{KITTI_LINE}\n{KITTI_LINE.replace('0', 'x', 1)}\n", "kitti", r"p:2: 'x' is not a number"),
    (f"{KITTI_LINE}\n\n{NAN_LINE}\n", "kitti", r"p:3: non-finite value 'nan'"),
    (f"{KITTI_LINE.replace('1', '2', 1)}\n", "kitti", r"p:1: rotation block is not a rotation"),
    ("-1 0 0 0 0 1 0 0 0 0 1 0\n", "kitti", r"p:1: rotation block is not a rotation .*det = -1"),
    ("# nothing\n\n", "kitti", r"p: no poses in file"),
    ("0.0 1 2 3 0 0 0 1\n0.1 1 2 3 0 0 0 2\n", "tum", r"p:2: quaternion norm 2 is not 1"),
    ("0.2 1 2 3 0 0 0 1\n0.1 1 2 3 0 0 0 1\n", "tum", r"p:2: stamp 0.1 is not after .* 0.2"),
    ("0.0 1 2 3 0 0 0 1 9\n", None, r"p:1: 9 values: neither KITTI \(12\) nor TUM \(8\)"),
    ("0.0 1 2 3 0 0 0 1\n", "kitti", r"p:1: expected 12 numbers"),
])
def test_malformed_files_name_file_and_line(tmp_path, text, fmt, message):
    f = tmp_path / "p"
    f.write_text(text)
    with pytest.raises(TrajectoryFileError, match=message) as info:
        load_trajectory(f, fmt)
    assert str(info.value).startswith(str(f)) and "\n" not in str(info.value)


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(TrajectoryFileError, match=r"absent.kitti: cannot read pose file"):
        load_trajectory(tmp_path / "absent.kitti")
    (tmp_path / "b").write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(TrajectoryFileError, match=r"b: not a text pose file"):
        load_trajectory(tmp_path / "b")


def test_different_lengths_name_the_longer_file_and_first_unmatched_line(tmp_path):
    write_kitti(tmp_path / "gt.kitti", poses(5))
    write_kitti(tmp_path / "est.kitti", poses(3))
    gt, est = load_trajectory(tmp_path / "gt.kitti"), load_trajectory(tmp_path / "est.kitti")
    expected = r"gt.kitti:4: pose 4 has no match: gt.kitti has 5 poses, .*est.kitti has 3"
    with pytest.raises(TrajectoryFileError, match=expected):
        check_same_length(gt, est)
    check_same_length(gt, gt)
