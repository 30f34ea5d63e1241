"""What the odometry core returns for each frame."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


FALLBACKS = ("guided", "runner-up", "predicted motion")  # the steps past the keyframe and the previous frame
TRACKED_BY = ("first frame", "keyframe", "previous frame", *FALLBACKS, "lost")


@dataclass
class OdometryEstimate:
    """The pose of the camera in the odometry frame at one image.

    stamp: capture time of the image, s. T_odom_cam: ``[4, 4]`` camera-to-odom (REP-103 optical
    camera frame; odom = the first camera frame). covariance: ``[6, 6]`` over
    ``(x, y, z, roll, pitch, yaw)`` of the pose in odom (m^2, rad^2), as nav_msgs/Odometry wants.
    T_delta: ``[4, 4]`` motion since the previous frame (previous camera frame), for the twist;
    delta_covariance: ``[6, 6]`` its covariance in that frame.
    lost: tracking failed on this frame (the pose is a constant-velocity prediction), or the frame
    came after a stamp gap longer than ``odometry.max_gap_s`` (the pose is the last one: nothing
    is extrapolated over a gap); the covariance is ``odometry.lost_sigma``'s.
    frame_id: the core's running index of the frame (a keyframe's id).
    keyframe_id, T_kf_cam: the keyframe this pose was chained from and the pose relative to it
    (``T_odom_cam = T_odom_kf @ T_kf_cam``), so a replay can re-chain from refined keyframes;
    None for lost frames. kf_covariance: ``[6, 6]`` of ``T_kf_cam`` in the keyframe's camera
    frame (None where T_kf_cam is).
    refined_keyframes: keyframe id -> ``[4, 4]`` T_odom_cam of the keyframes that bundle
    adjustment moved since the previous estimate (applied before this frame was tracked).
    tracked_by: which step of the tracking chain gave the pose, one of :data:`TRACKED_BY`: the
    solver's pose against the keyframe, against the previous frame or on the matches guided by
    the predicted motion, a runner-up of the solver's, the predicted motion refined; the first
    frame of a stream, or lost.
    restarted: the first frame of another stream, where the stamps jumped back (a looped or
    restarted bag): the core reset, and this pose starts a new trajectory at the origin.
    """

    stamp: float
    T_odom_cam: np.ndarray
    covariance: np.ndarray
    T_delta: np.ndarray
    delta_covariance: np.ndarray = field(default_factory=lambda: np.eye(6))
    lost: bool = False
    is_keyframe: bool = False
    n_matches: int = 0
    n_inliers: int = 0
    n_nodes: int = 0
    message: str = ""
    timing_ms: dict = field(default_factory=dict)
    frame_id: int = 0
    keyframe_id: int | None = None
    T_kf_cam: np.ndarray | None = None
    kf_covariance: np.ndarray | None = None
    refined_keyframes: dict = field(default_factory=dict)
    tracked_by: str = "first frame"
    restarted: bool = False
