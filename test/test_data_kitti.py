"""The KITTI odometry loader: layout, lazy images, the paper's frame spacing and T_rel."""
import cv2
import numpy as np
import pytest

from epigraph_vo.data.kitti import (FRAME_SPACINGS, KittiError, KittiSequence, format_calib, format_poses,
                                    format_times, frame_offset, read_calib)
from epigraph_vo.data.kitti_writer import match_ground_truth
from epigraph_vo.geometry import invert, make_pose, so3_exp

K = np.array([[718.856, 0.0, 607.1928], [0.0, 718.856, 185.2157], [0.0, 0.0, 1.0]])


def random_poses(n, rng):
    """A random SE(3) walk ``[n, 4, 4]`` starting at the identity."""
    poses = [np.eye(4)]
    for _ in range(n - 1):
        poses.append(poses[-1] @ make_pose(so3_exp(rng.normal(0, 0.05, 3)), rng.normal([0, 0, 1], 0.2)))
    return np.stack(poses)


def make_kitti(root, n=25, colour=False, rng=None):
    """A KITTI-layout sequence 04 with n small images at 10 Hz; returns (sequence dir, poses)."""
    rng = rng or np.random.default_rng(0)
    seq = root / "sequences" / "04"
    cam = "image_2" if colour else "image_0"
    (seq / cam).mkdir(parents=True)
    for i in range(n):
        shape = (24, 40, 3) if colour else (24, 40)
        cv2.imwrite(str(seq / cam / f"{i:06d}.png"), rng.integers(0, 255, shape, dtype=np.uint8))
    calib = format_calib(K).splitlines()
    calib[2] = "P2: " + " ".join(str(x) for x in np.hstack([K * 2, [[1], [2], [3]]]).reshape(-1))
    (seq / "calib.txt").write_text("\n".join(calib) + "\n")
    (seq / "times.txt").write_text(format_times(np.arange(n) * 0.1036))
    poses = random_poses(n, rng)
    (root / "poses").mkdir()
    (root / "poses" / "04.txt").write_text(format_poses(poses))
    return seq, poses


def test_reads_calib_times_poses_and_images_lazily(tmp_path):
    seq_dir, poses = make_kitti(tmp_path)
    seq = KittiSequence(seq_dir)
    assert len(seq) == 25 and np.allclose(seq.K, K)
    assert np.allclose(seq.poses, poses, atol=1e-8)
    assert seq.poses_path == tmp_path / "poses" / "04.txt"
    # lazy: a file replaced after opening is what a later read returns
    new = np.full((24, 40), 7, np.uint8)
    cv2.imwrite(str(seq_dir / "image_0" / "000003.png"), new)
    frame = seq[3]
    assert np.array_equal(frame.image, new) and frame.stamp == pytest.approx(0.3108)
    assert frame.image.dtype == np.uint8 and np.allclose(frame.K, K)
    assert seq[-1].stamp == pytest.approx(24 * 0.1036)
    with pytest.raises(IndexError):
        seq[25]


def test_colour_camera_is_grey_with_its_own_projection(tmp_path):
    seq_dir, _ = make_kitti(tmp_path, colour=True)
    seq = KittiSequence(seq_dir, camera=2)
    assert seq[0].image.ndim == 2
    assert np.allclose(seq.K, 2 * K)


def test_frame_spacing_pairs_and_relative_pose(tmp_path):
    seq_dir, poses = make_kitti(tmp_path)
    seq = KittiSequence(seq_dir)
    assert seq.rate_hz == pytest.approx(1 / 0.1036)
    # the paper's spacings at KITTI's ~9.65 Hz: d = round(f * s)
    assert [frame_offset(seq.rate_hz, s) for s in FRAME_SPACINGS] == [1, 5, 10, 14, 19]
    pairs = seq.pairs(1.0)
    assert pairs[0] == (0, 10) and pairs[-1] == (14, 24) and len(pairs) == 15
    for i, j in pairs[:3]:
        T_rel = seq.relative_pose(i, j)
        assert np.allclose(poses[i] @ T_rel, poses[j], atol=1e-7)
        assert np.allclose(T_rel, invert(poses[i]) @ poses[j], atol=1e-7)


def test_explicit_poses_file_and_no_ground_truth(tmp_path):
    seq_dir, poses = make_kitti(tmp_path)
    other = tmp_path / "other.txt"
    other.write_text(format_poses(poses[::-1]))
    assert np.allclose(KittiSequence(seq_dir, poses=other).poses, poses[::-1], atol=1e-8)
    (tmp_path / "poses" / "04.txt").unlink()
    seq = KittiSequence(seq_dir)
    assert seq.poses is None
    with pytest.raises(KittiError, match="no ground-truth"):
        seq.relative_pose(0, 1)
    with pytest.raises(KittiError, match="missing.txt: file not found"):
        KittiSequence(seq_dir, poses=tmp_path / "missing.txt")


def test_malformed_files_name_file_and_line(tmp_path):
    bad = tmp_path / "calib.txt"
    bad.write_text("P0: 1 2 3\n")
    with pytest.raises(KittiError, match=r"calib.txt:1: expected 12 numbers, got 3"):
        read_calib(bad)
    seq_dir, poses = make_kitti(tmp_path / "d")
    (tmp_path / "d" / "poses" / "04.txt").write_text(format_poses(poses[:5]))
    with pytest.raises(KittiError, match=r"04.txt: 5 poses but 25 images"):
        KittiSequence(seq_dir)
    (seq_dir / "times.txt").write_text("0.0\nabc\n")
    with pytest.raises(KittiError, match=r"times.txt:2: expected numbers"):
        KittiSequence(seq_dir)


def test_ground_truth_is_matched_to_images_by_stamp():
    poses = random_poses(4, np.random.default_rng(1))
    gt_stamps = np.array([0.3, 0.1, 0.2, 0.0])  # out of order, as several publishers may be
    matched = match_ground_truth(np.array([0.0, 0.1, 0.2]), gt_stamps, poses)
    assert np.allclose(matched, poses[[3, 1, 2]])
    assert match_ground_truth(np.array([0.0, 0.15]), gt_stamps, poses) is None
