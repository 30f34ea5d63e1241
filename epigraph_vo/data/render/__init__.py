"""A procedural street scene seen from a car camera, ray cast in numpy (see docs/RENDERER.md)."""
from epigraph_vo.data.render.sequence import RenderError, StreetSequence, kitti_like_intrinsics

__all__ = ["RenderError", "StreetSequence", "kitti_like_intrinsics"]
