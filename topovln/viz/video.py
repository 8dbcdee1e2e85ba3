"""MP4 files from RGB frames (OpenCV's writer, written atomically).

Example:
    >>> write_mp4("runs/x/videos/episode.mp4", frames, fps=4)   # frames: uint8 [T, H, W, 3]
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from topovln.io import atomic_path


def write_mp4(path: str | os.PathLike[str], frames: np.ndarray, fps: int = 4) -> Path:
    """Write RGB uint8 frames [T, H, W, 3] as an mp4 (mp4v) video at ``path``."""
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8 or not len(frames):
        raise ValueError(
            f"write_mp4: expected uint8 frames [T, H, W, 3], got {frames.dtype} {frames.shape}"
        )
    path = Path(path)
    height, width = frames.shape[1:3]
    with atomic_path(path) as tmp:
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
        if not writer.isOpened():
            raise OSError(f"OpenCV cannot write mp4 video {path}")
        for frame in frames:
            writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        writer.release()
    return path
