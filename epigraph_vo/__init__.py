"""epigraph_vo: monocular visual odometry from relational epipolar graphs.

The core (everything but :mod:`epigraph_vo.ros`) is plain Python on numpy and torch and never
imports rclpy, so it runs and is tested without a ROS 2 install.
"""

__version__ = "0.1.0"
