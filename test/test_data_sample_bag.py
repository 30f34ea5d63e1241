"""The committed sample bag is what bags/README.md says regenerates it."""
from pathlib import Path

import numpy as np

from epigraph_vo.data.bag import EPOCH_OFFSET_S, BagSequence, read_ground_truth
from epigraph_vo.data.render import StreetSequence

BAGS = Path(__file__).resolve().parents[1] / "bags"
SAMPLE = BAGS / "sample_street"


def test_sample_bag_size_and_content():
    assert sum(p.stat().st_size for p in BAGS.rglob("*") if p.is_file()) < 25e6
    frames = BagSequence(SAMPLE)
    assert len(frames) == 100 and frames.image_topic == "camera/image_raw"
    stamps, poses = read_ground_truth(SAMPLE)
    assert np.allclose(stamps - EPOCH_OFFSET_S, np.arange(100) * 0.1, atol=1e-6)
    assert np.allclose(poses[0], np.eye(4)) and 60.0 < np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1).sum()


def test_sample_bag_matches_a_fresh_render():
    street = StreetSequence(100, seed=0, exposure_jitter=0.05, noise=1.0)
    frames = iter(BagSequence(SAMPLE))
    for i in range(2):
        frame = next(frames)
        assert np.array_equal(frame.image, street[i].image)
        assert np.allclose(frame.K, street.K)
    _, poses = read_ground_truth(SAMPLE)
    assert np.allclose(poses, street.poses, atol=1e-9)
