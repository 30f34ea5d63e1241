"""Evaluation: trajectory files, alignment, and the metrics of the paper and of KITTI (numpy only).

Poses are ``[N, 4, 4]`` camera-to-world ``T_w_c`` arrays (``CONVENTIONS.md``). Plotting lives in
:mod:`epigraph_vo.evaluation.plot` and imports matplotlib only when called.
"""
from epigraph_vo.evaluation.align import (ALIGN_MODES, DEFAULT_ALIGN, AlignmentError,
                                          align_trajectory, alignment, apply_sim3, umeyama)
from epigraph_vo.evaluation.metrics import (KittiError, ape, ate_rmse, distances, dre_deg,
                                            dte_deg, kitti_odometry_error, pair_errors,
                                            pose_auc, relative_poses, rpe)
from epigraph_vo.evaluation.summary import EvaluationError, EvaluationResult, evaluate
from epigraph_vo.evaluation.trajectory import (FORMATS, TrajectoryFile, TrajectoryFileError,
                                               check_same_length, detect_format, load_trajectory,
                                               read_kitti, read_tum, write_kitti, write_tum)

__all__ = [
    "ALIGN_MODES", "DEFAULT_ALIGN", "AlignmentError", "align_trajectory", "alignment",
    "apply_sim3", "umeyama", "KittiError", "ape", "ate_rmse", "distances", "dre_deg", "dte_deg",
    "kitti_odometry_error", "pair_errors", "pose_auc", "relative_poses", "rpe",
    "EvaluationError", "EvaluationResult", "evaluate", "FORMATS", "TrajectoryFile",
    "TrajectoryFileError", "check_same_length", "detect_format", "load_trajectory", "read_kitti",
    "read_tum", "write_kitti", "write_tum",
]
