"""rosbag2 round trips with rosbags: kitti2bag -> BagSequence / read_ground_truth -> bag2kitti."""
import cv2
import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from epigraph_vo import cli
from epigraph_vo.config import RosConfig
from epigraph_vo.data.bag import EPOCH_OFFSET_S, BagError, BagSequence, read_ground_truth, write_odometry_bag
from epigraph_vo.data.kitti import KittiSequence
from epigraph_vo.data.kitti_writer import write_kitti_sequence
from epigraph_vo.data.render import StreetSequence
from epigraph_vo.odometry.estimate import OdometryEstimate


@pytest.fixture(scope="module")
def kitti(tmp_path_factory):
    """A rendered 4-frame KITTI sequence (160 x 48) with ground truth."""
    street = StreetSequence(4, seed=7, width=160, height=48)
    root = tmp_path_factory.mktemp("kitti") / "street"
    return KittiSequence(write_kitti_sequence(root, street, poses=street.poses, progress=False))


@pytest.mark.parametrize("storage,compressed", [("mcap", False), ("sqlite3", False), ("mcap", True)])
def test_kitti2bag_round_trip(kitti, tmp_path, storage, compressed):
    bag = tmp_path / "bag"
    args = ["kitti2bag", "--sequence", str(kitti.root), "--out", str(bag), "--storage", storage]
    assert cli.main(args + (["--compressed"] if compressed else [])) == 0
    with AnyReader([bag]) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["storage_identifier"] == storage
    # Jazzy's type hashes, so that `ros2 bag play` on Jazzy accepts the topics
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    for topic in info["topics_with_message_count"]:
        meta = topic["topic_metadata"]
        assert meta["type_description_hash"] == jazzy.hash_rihs01(meta["type"])
    image_topic = "camera/image_raw/compressed" if compressed else "camera/image_raw"
    assert topics == {image_topic: "sensor_msgs/msg/CompressedImage" if compressed else "sensor_msgs/msg/Image",
                      "camera/camera_info": "sensor_msgs/msg/CameraInfo", "ground_truth": "nav_msgs/msg/Odometry"}
    frames = BagSequence(bag)
    assert len(frames) == len(kitti) and frames.image_topic == image_topic
    for i, frame in enumerate(frames):
        assert np.array_equal(frame.image, kitti[i].image)  # png and mono8 are lossless
        assert frame.stamp - EPOCH_OFFSET_S == pytest.approx(kitti.stamps[i], abs=1e-6)
        assert np.allclose(frame.K, kitti.K)
    stamps, poses = read_ground_truth(bag)
    assert np.allclose(poses, kitti.poses, atol=1e-9)
    assert np.allclose(stamps - EPOCH_OFFSET_S, kitti.stamps, atol=1e-6)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]  # no temporaries left


def test_bag2kitti_restores_the_sequence(kitti, tmp_path):
    bag = tmp_path / "bag"
    assert cli.main(["kitti2bag", "--sequence", str(kitti.root), "--out", str(bag), "--compressed"]) == 0
    assert cli.main(["bag2kitti", "--bag", str(bag), "--out", str(tmp_path / "back"), "--sequence", "07"]) == 0
    back = KittiSequence(tmp_path / "back" / "sequences" / "07")
    assert np.allclose(back.stamps, kitti.stamps) and np.allclose(back.K, kitti.K)
    assert np.allclose(back.poses, kitti.poses, atol=1e-8)
    assert all(np.array_equal(back[i].image, kitti[i].image) for i in range(len(kitti)))


def _foreign_bag(path, encoding):
    """A bag as another driver writes it: /cam/image (colour raw or jpeg), /cam/camera_info."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    T = ts.types
    rgb = np.zeros((30, 50, 3), np.uint8)
    rgb[:, :25] = (200, 100, 10)  # r, g, b
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=12, nanosec=500_000_000),
                                      frame_id="cam")
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        if encoding == "jpeg":
            conn = writer.add_connection("/cam/image/compressed", "sensor_msgs/msg/CompressedImage", typestore=ts)
            data = cv2.imencode(".jpg", rgb[:, :, ::-1])[1].reshape(-1)
            msg = T["sensor_msgs/msg/CompressedImage"](header=header, format="jpeg", data=data)
        else:
            conn = writer.add_connection("/cam/image", "sensor_msgs/msg/Image", typestore=ts)
            pixels = rgb if encoding == "rgb8" else rgb[:, :, ::-1]
            step = 50 * 3 + 2  # padded rows, as some drivers send
            data = np.zeros((30, step), np.uint8)
            data[:, :150] = pixels.reshape(30, 150)
            msg = T["sensor_msgs/msg/Image"](header=header, height=30, width=50, encoding=encoding, is_bigendian=0,
                                             step=step, data=data.reshape(-1))
        writer.write(conn, 1, ts.serialize_cdr(msg, conn.msgtype))
        info = writer.add_connection("/cam/camera_info", "sensor_msgs/msg/CameraInfo", typestore=ts)
        K = np.array([100.0, 0, 25, 0, 100.0, 15, 0, 0, 1])
        roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
        writer.write(info, 2, ts.serialize_cdr(T["sensor_msgs/msg/CameraInfo"](
            header=header, height=30, width=50, distortion_model="plumb_bob", d=np.zeros(5), k=K,
            r=np.eye(3).reshape(-1), p=np.zeros(12), binning_x=0, binning_y=0, roi=roi), info.msgtype))


@pytest.mark.parametrize("encoding", ["rgb8", "bgr8", "jpeg"])
def test_reader_makes_grey_frames_from_colour_and_jpeg(tmp_path, encoding):
    _foreign_bag(tmp_path / "bag", encoding)
    frames = BagSequence(tmp_path / "bag", image_topic="/cam/image", camera_info_topic="/cam/camera_info")
    (frame,) = list(frames)
    assert frame.stamp == pytest.approx(12.5) and frame.image.shape == (30, 50)
    grey = 0.299 * 200 + 0.587 * 100 + 0.114 * 10
    assert abs(float(frame.image[:, :20].mean()) - grey) < 3 and frame.image[:, 30:].max() < 3
    assert frame.K[0, 0] == 100.0 and frame.K[1, 2] == 15.0


def test_missing_topics_name_what_is_there(tmp_path):
    _foreign_bag(tmp_path / "bag", "rgb8")
    with pytest.raises(BagError, match=r"no image topic 'camera/image_raw'.*present: /cam/image \("):
        BagSequence(tmp_path / "bag")
    with pytest.raises(BagError, match="no usable CameraInfo on 'camera/camera_info'"):
        BagSequence(tmp_path / "bag", image_topic="/cam/image")
    assert len(BagSequence(tmp_path / "bag", image_topic="/cam/image", K=np.eye(3))) == 1
    with pytest.raises(BagError, match="no ground-truth topic 'ground_truth'"):
        read_ground_truth(tmp_path / "bag")


def test_odometry_bag_holds_the_base_frame_pose(tmp_path):
    rng = np.random.default_rng(0)
    poses = [np.eye(4)]
    for _ in range(4):
        step = np.eye(4)
        step[:3, 3] = rng.normal([0, 0, 1], 0.1)
        poses.append(poses[-1] @ step)
    estimates = [OdometryEstimate(stamp=100.0 + 0.1 * i, T_odom_cam=T, covariance=np.eye(6) * 0.01,
                                  T_delta=np.linalg.inv(poses[max(i - 1, 0)]) @ T) for i, T in enumerate(poses)]
    ros = RosConfig(base_to_camera=[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])  # identity: the camera itself
    write_odometry_bag(tmp_path / "odo", estimates, ros, storage="sqlite3")
    stamps, read = read_ground_truth(tmp_path / "odo", topic=ros.odom_topic)
    assert np.allclose(read, np.stack(poses), atol=1e-9) and np.allclose(stamps, 100.0 + 0.1 * np.arange(5))
    with AnyReader([tmp_path / "odo"]) as reader:
        conn, _, raw = next(iter(reader.messages()))
        msg = reader.deserialize(raw, conn.msgtype)
    assert (msg.header.frame_id, msg.child_frame_id) == (ros.odom_frame, ros.child_frame)
    assert msg.pose.covariance[0] == pytest.approx(0.01)


def test_a_bag_recorded_through_a_lens_reads_back_undistorted(tmp_path):
    """A bag whose CameraInfo carries the lens's plumb_bob d gives the frames vo_node would see
    (ros.undistort): near the pinhole frames, where the raw ones are far from them."""
    from epigraph_vo.data.bag import write_camera_bag
    from epigraph_vo.data.undistortion import through_lens

    street = StreetSequence(3, seed=11, width=320, height=96)
    pinhole = list(street)
    d = [-0.3, 0.1, 0.0, 0.0, 0.0]
    raw = [f._replace(image=through_lens(f.image, f.K, d)) for f in pinhole]
    write_camera_bag(tmp_path / "lens", raw, progress=False, distortion=d)
    frames = list(BagSequence(tmp_path / "lens"))
    as_recorded = list(BagSequence(tmp_path / "lens", undistort=False))
    inner = (slice(10, -10), slice(20, -20))  # the corners the remap leaves black
    for f, g, r in zip(frames, pinhole, as_recorded):
        assert np.allclose(f.K, g.K)
        undistorted_err = np.abs(f.image[inner].astype(float) - g.image[inner]).mean()
        raw_err = np.abs(r.image[inner].astype(float) - g.image[inner]).mean()
        assert undistorted_err < 0.25 * raw_err, (undistorted_err, raw_err)
