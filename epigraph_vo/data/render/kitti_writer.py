"""Writing a rendered drive in the KITTI odometry layout, atomically and with a progress bar."""
from __future__ import annotations

import os
from pathlib import Path

from epigraph_vo.data.kitti import format_calib, format_poses, format_times
from epigraph_vo.data.render.sequence import RenderError, StreetSequence
from epigraph_vo.files import atomic_path


def write_kitti_layout(sequence: StreetSequence, out: str | os.PathLike, name: str = "00",
                       overwrite: bool = False, progress: bool = True) -> Path:
    """Render every frame into ``out/sequences/<name>/image_0`` with calib, times and poses.

    ``out`` appears only when complete (temporary folder, renamed at the end); an existing,
    non-empty ``out`` is replaced only with ``overwrite``. Returns the sequence folder.
    """
    import cv2
    from tqdm import tqdm

    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not overwrite:
        raise RenderError(f"{out}: exists and is not empty (pass --force to replace it)")
    with atomic_path(out) as tmp:
        seq_dir = tmp / "sequences" / name
        (seq_dir / "image_0").mkdir(parents=True)
        (tmp / "poses").mkdir()
        for i in tqdm(range(len(sequence)), desc="render", unit="frame", disable=not progress):
            if not cv2.imwrite(str(seq_dir / "image_0" / f"{i:06d}.png"), sequence[i]):
                raise RenderError(f"{seq_dir / 'image_0'}: cannot write images")
        (seq_dir / "calib.txt").write_text(format_calib(sequence.K))
        (seq_dir / "times.txt").write_text(format_times(sequence.stamps))
        (tmp / "poses" / f"{name}.txt").write_text(format_poses(sequence.poses))
    return out / "sequences" / name
