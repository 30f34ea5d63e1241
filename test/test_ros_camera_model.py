"""vo_node on a camera's stream: a CameraInfo with lens distortion is undistorted before matching
(ros.undistort), an image whose size is not camera_info's is skipped with a warning, the node
going on, and the compressed transport (ros.image_transport) is decoded. Over real DDS, the
sample bag's frames seen through a barrel-distorting lens."""
import numpy as np
import pytest

from epigraph_vo.data.undistortion import through_lens
from ros_harness import node_session

D = [-0.2, 0.05, 0.0, 0.0, 0.0]  # plumb_bob: 25-40 px of barrel at the sample frames' corners
N_FRAMES = 30


@pytest.fixture(scope="module")
def distorted_frames():
    from pathlib import Path

    from epigraph_vo.data.bag import BagSequence

    frames = BagSequence(Path(__file__).resolve().parents[1] / "bags" / "sample_street")
    return [f._replace(image=through_lens(f.image, f.K, D)) for _, f in zip(range(N_FRAMES), frames)]


def publish_through_lens(peer, f):
    """One frame seen through the lens, and its CameraInfo with the lens' D (P: the pinhole K);
    returns the CameraInfo."""
    stamp = peer.stamp(f.stamp)
    info = peer.camera_info(f.K, f.image.shape[1], f.image.shape[0], stamp)
    info.distortion_model, info.d = "plumb_bob", D
    info.p = np.hstack([f.K, np.zeros((3, 1))]).reshape(-1).tolist()
    peer.info_pub.publish(info)
    peer.image_pub.publish(peer.image(f.image, stamp))
    return info


def test_a_distorted_camera_is_undistorted_and_a_wrong_size_image_is_skipped(tmp_path, distorted_frames):
    from pathlib import Path

    from epigraph_vo.data.bag import read_ground_truth

    truth_stamps, truth_poses = read_ground_truth(Path(__file__).resolve().parents[1] / "bags" / "sample_street")
    log = tmp_path / "vo_node.log"
    with node_session(log, ["ros.processing_policy:=every_frame", "solver.method:=magsac"]) as (proc, peer, _):
        assert peer.wait_for_node(60.0), log.read_text()
        for f in distorted_frames:
            publish_through_lens(peer, f)
            peer.spin_for(0.1)
        assert peer.wait_for(lambda: len(peer.odom) >= 0.9 * N_FRAMES, timeout=60.0), log.read_text()
        peer.wait_for(lambda: len(peer.odom) == N_FRAMES, timeout=10.0)  # the last ones in hand
        peer.spin_for(1.0)
        text = log.read_text()
        assert "undistorting 640x192 images (plumb_bob" in text, text
        # the track heads where the true one does (the odometry's frame: the first camera's)
        p = peer.odom[-1].pose.pose.position
        stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in peer.odom]
        T0, T1 = (truth_poses[np.argmin(np.abs(truth_stamps - t))] for t in (stamps[0], stamps[-1]))
        true = (np.linalg.inv(T0) @ T1)[:3, 3]
        estimated = np.array([p.x, p.y, p.z])
        cos = true @ estimated / (np.linalg.norm(true) * np.linalg.norm(estimated))
        assert np.degrees(np.arccos(min(cos, 1.0))) < 5.0, (true, estimated)
        count = len(peer.odom)
        last = distorted_frames[-1]
        peer.image_pub.publish(peer.image(last.image[:96, :320].copy(), peer.stamp(last.stamp + 0.1)))
        peer.spin_for(1.5)
        assert proc.poll() is None and len(peer.odom) == count
        assert "image skipped: it is 320x96, camera_info is for 640x192" in log.read_text()


def test_the_compressed_transport_is_decoded_and_keyframes_are_published_as_images(tmp_path, distorted_frames):
    """ros.image_transport compressed: jpeg on <image topic>/compressed, as image_transport's
    republisher or a drone's bandwidth-saving driver sends it; the image topic remapped as the
    launch file's ``image:=`` does, which moves its compressed twin with it."""
    import cv2
    from sensor_msgs.msg import CompressedImage, Image

    frames = distorted_frames[:15]
    log = tmp_path / "vo_node.log"
    params = ["ros.processing_policy:=every_frame", "solver.method:=magsac", "ros.image_transport:=compressed"]
    with node_session(log, params, remaps=["camera/image_raw:=/drone/cam/image"]) as (proc, peer, _):
        keyframes = peer.record(Image, "keyframe/image")
        jpeg_pub = peer.node.create_publisher(CompressedImage, "/drone/cam/image/compressed", 10)
        assert peer.wait_for(lambda: jpeg_pub.get_subscription_count() > 0, 60.0), log.read_text()
        peer.spin_for(1.0)
        for f in frames:
            stamp = peer.stamp(f.stamp)
            info = peer.camera_info(f.K, f.image.shape[1], f.image.shape[0], stamp)
            info.distortion_model, info.d = "plumb_bob", D
            peer.info_pub.publish(info)
            msg = CompressedImage(format="jpeg", data=cv2.imencode(".jpg", f.image)[1].tobytes())
            msg.header.stamp = stamp
            jpeg_pub.publish(msg)
            peer.spin_for(0.1)
        assert peer.wait_for(lambda: len(peer.odom) >= len(frames) - 1, timeout=60.0), log.read_text()
        peer.spin_for(1.0)
        assert keyframes and {k.encoding for k in keyframes} == {"mono8"}
        first = keyframes[0]
        assert (first.height, first.width) == frames[0].image.shape
        stamps = {round(f.stamp, 6) for f in frames}
        assert all(round(k.header.stamp.sec + 1e-9 * k.header.stamp.nanosec, 6) in stamps for k in keyframes)


def test_with_overlap_the_next_image_is_undistorted_and_described_ahead_for_the_same_poses(tmp_path, distorted_frames):
    """odometry.overlap in the node: while the worker solves one image, the core's prefetch thread
    undistorts and describes the one queued after it. The poses are those of the core run on the
    same images one at a time, and /diagnostics counts the frames that were described ahead."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from epigraph_vo import config
    from epigraph_vo.data.frame import Frame
    from epigraph_vo.data.undistortion import Undistortion, camera_model
    from epigraph_vo.odometry import VisualOdometry

    frames = distorted_frames[:20]
    log = tmp_path / "vo_node.log"
    params = ["ros.processing_policy:=every_frame", "solver.method:=magsac", "odometry.overlap:=true",
              "ros.image_qos_reliability:=reliable", "ros.image_qos_depth:=100"]
    camera = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
    with node_session(log, params, image_qos=camera) as (proc, peer, _):
        diagnostics = peer.record(DiagnosticArray, "/diagnostics")
        assert peer.wait_for_node(60.0), log.read_text()
        for f in frames:  # a burst: the images queue, so each has one waiting behind it
            info = publish_through_lens(peer, f)
            peer.spin_for(0.01)
        assert peer.wait_for(lambda: len(peer.odom) == len(frames), timeout=60.0), log.read_text()
        peer.spin_for(1.5)
    undistort = Undistortion(camera_model(info))
    vo = VisualOdometry(config.from_dict({"solver": {"method": "magsac"}}))
    reference = [vo.process(Frame(f.stamp, undistort(f.image), undistort.K)) for f in frames]
    for msg, est in zip(peer.odom, reference, strict=True):
        p = msg.pose.pose.position
        np.testing.assert_allclose([p.x, p.y, p.z], est.T_odom_cam[:3, 3], atol=1e-9)
    values = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
    assert int(values["frames described ahead (odometry.overlap)"]) >= len(frames) // 2, values
