"""The odometry core, free of ROS: ``VisualOdometry.process(frame) -> OdometryEstimate``."""
from epigraph_vo.odometry.estimate import OdometryEstimate
from epigraph_vo.odometry.visual_odometry import VisualOdometry

__all__ = ["OdometryEstimate", "VisualOdometry"]
