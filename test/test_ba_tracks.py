"""Tracks chained from pairwise matches, and their triangulation (epigraph_vo.ba)."""
import numpy as np

from epigraph_vo.ba.synthetic import KITTI_K, street_scene
from epigraph_vo.ba.tracks import PairMatches, build_tracks, node_codes, pixel_cells
from epigraph_vo.ba.triangulation import reprojection_errors, triangulate_tracks


def _pair(i, j, a, b):
    return PairMatches(i, j, np.asarray(a, float), np.asarray(b, float))


def test_sift_like_matches_chain_into_tracks_over_four_keyframes():
    # point A is matched in (0,1), (1,2), (2,3) with identical pixels in the shared keyframes
    A = [[100.0, 50.0], [110.0, 52.0], [121.5, 54.0], [133.0, 56.0]]
    B = [[300.0, 80.0], [305.0, 81.0], [310.0, 82.0]]  # seen in keyframes 0-2 only
    pairs = [_pair(0, 1, [A[0], B[0]], [A[1], B[1]]),
             _pair(1, 2, [A[1], B[1]], [A[2], B[2]]),
             _pair(2, 3, [A[2]], [A[3]])]
    tracks = build_tracks(pairs, cell_px=1.0)
    assert tracks.n_tracks == 2
    assert sorted(tracks.lengths().tolist()) == [3, 4]
    long = int(np.argmax(tracks.lengths()))
    rows = tracks.track == long
    assert tracks.view[rows].tolist() == [0, 1, 2, 3]
    np.testing.assert_allclose(tracks.pixels[rows], A)


def test_detector_free_positions_chain_within_a_cell():
    # LoFTR-like: the refined position in keyframe 1 differs by a fraction of a pixel per pair
    pairs = [_pair(0, 1, [[40.0, 40.0]], [[80.2, 40.1]]),
             _pair(1, 2, [[79.9, 39.8]], [[120.0, 41.0]])]
    assert build_tracks(pairs, cell_px=1.0).n_tracks == 1
    assert build_tracks(pairs, cell_px=1.0).lengths().tolist() == [3]
    # with a finer cell the two positions are different keypoints: two 2-view tracks
    assert build_tracks(pairs, cell_px=0.1).lengths().tolist() == [2, 2]


def test_track_landing_twice_in_one_keyframe_is_dropped():
    pairs = [_pair(0, 1, [[10.0, 10.0], [10.0, 10.0], [50.0, 50.0]],
                   [[20.0, 10.0], [30.0, 10.0], [60.0, 50.0]])]
    tracks = build_tracks(pairs, cell_px=1.0)
    assert tracks.n_tracks == 1 and tracks.n_ambiguous == 1
    np.testing.assert_allclose(tracks.pixels[tracks.view == 0], [[50.0, 50.0]])


def test_blocked_keypoints_are_ignored():
    pairs = [_pair(0, 1, [[10.0, 10.0], [50.0, 50.0]], [[20.0, 10.0], [60.0, 50.0]])]
    blocked = node_codes(1, pixel_cells(np.array([[60.0, 50.0]]), 1.0))
    tracks = build_tracks(pairs, cell_px=1.0, blocked=blocked)
    assert tracks.n_tracks == 1
    assert tracks.pixels[tracks.view == 1].tolist() == [[20.0, 10.0]]


def test_no_matches_give_no_tracks():
    tracks = build_tracks([_pair(0, 1, np.zeros((0, 2)), np.zeros((0, 2)))], cell_px=1.0)
    assert tracks.n_tracks == 0 and len(tracks) == 0


def test_triangulation_recovers_street_points_with_true_poses():
    scene = street_scene(n_keyframes=5, n_points=300, noise_px=0.0, seed=3)
    pairs = [PairMatches(i, i + 1, *scene.matches(i, i + 1)) for i in range(4)]
    tracks = build_tracks(pairs, cell_px=0.5)
    assert tracks.lengths().max() >= 3
    K = np.stack([KITTI_K] * 5)
    marks = triangulate_tracks(tracks, scene.poses, K)
    assert marks.valid.all()
    errors = reprojection_errors(marks.points, tracks, scene.poses, K)
    assert errors.max() < 1e-6
    assert (marks.parallax_deg > 0).all()


def test_points_behind_a_camera_are_invalid():
    # two cameras 1 m apart along z; a point seen "ahead" by rays that meet behind both
    poses = np.stack([np.eye(4), np.eye(4)])
    poses[1, 2, 3] = 1.0
    K = np.stack([KITTI_K] * 2)
    cx, cy, f = KITTI_K[0, 2], KITTI_K[1, 2], KITTI_K[0, 0]
    # X = (1, 0, -5): projects at u = cx + f * 1 / -5 and u = cx + f * 1 / -6 (z < 0 in both)
    pairs = [_pair(0, 1, [[cx - f / 5.0, cy]], [[cx - f / 6.0, cy]])]
    tracks = build_tracks(pairs, cell_px=0.01)
    marks = triangulate_tracks(tracks, poses, K)
    assert not marks.valid.any()
