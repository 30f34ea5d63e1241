"""Geometry core: cameras, rotations, SE(3), and two-view epipolar geometry (numpy).

Conventions (``CONVENTIONS.md``): poses are camera-to-world ``T_w_c``; the relative pose of image 2
in image 1 is ``T_rel = inv(T_w_1) @ T_w_2``; ``E = [t]x R`` with ``(R, t) = inv(T_rel)`` so that
``x2^T E x1 = 0`` on normalized points; quaternions are ``(w, x, y, z)`` with ``w >= 0``.
Torch twins for the network live in :mod:`epigraph_vo.geometry.torch_ops`.
"""
from epigraph_vo.geometry.camera import PinholeCamera, mean_focal, normalize_points
from epigraph_vo.geometry.rotation import (canonical_quat, quat_to_rot, rot_to_quat,
                                           rotation_angle_deg, so3_exp, so3_log)
from epigraph_vo.geometry.se3 import (camera2_centre, compose, essential_from_relative_pose,
                                      essential_from_Rt, invert, make_pose, relative_pose, skew)
from epigraph_vo.geometry.epipolar import (EpipolarError, decompose_essential, eight_point,
                                           hartley_normalization, project_to_essential,
                                           recover_relative_pose, sampson_distance)

__all__ = [
    "PinholeCamera", "mean_focal", "normalize_points", "canonical_quat", "quat_to_rot", "rot_to_quat",
    "rotation_angle_deg", "so3_exp", "so3_log", "camera2_centre", "compose", "essential_from_relative_pose",
    "essential_from_Rt", "invert", "make_pose", "relative_pose", "skew", "EpipolarError",
    "decompose_essential", "eight_point", "hartley_normalization", "project_to_essential",
    "recover_relative_pose", "sampson_distance",
]
