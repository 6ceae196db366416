"""Path B source: a folder of plain videos with no annotations.

``sources.<name>: {adapter: video, path, task, intrinsics, camera_motion, max_side_px,
max_duration_s}``. Its episodes do not exist until the ``hands`` and ``segment`` stages
have run, so :func:`list_episodes` is empty and :func:`list_videos` names the inputs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ego2robot.geometry.camera import intrinsics_from_fovy, scale_intrinsics
from ego2robot.io import video
from ego2robot.sources.common import safe_id, source_root

VIDEO_SUFFIXES = (".mp4", ".mov", ".mkv", ".avi", ".webm")
PATH_B = True  # episodes come from the segment checkpoint
LAYOUTS = tuple(f"<path>/*{suffix}" for suffix in VIDEO_SUFFIXES)


def _videos(cfg: dict[str, Any]) -> dict[str, Path]:
    root = source_root(cfg, "video")
    return {safe_id(p.stem): p for p in sorted(root.iterdir()) if p.suffix.lower() in VIDEO_SUFFIXES}


def list_episodes(cfg: dict[str, Any]) -> list[str]:
    return []


def list_videos(cfg: dict[str, Any]) -> list[str]:
    return list(_videos(cfg))


def video_file(cfg: dict[str, Any], name: str) -> Path:
    return _videos(cfg)[name]


def read_video(cfg: dict[str, Any], path: str | Path, default_fovy_deg: float) -> tuple[np.ndarray, float, np.ndarray]:
    """(frames (T, H, W, 3) at the working size, fps, K at that size) of one video."""
    info = video.video_info(path)
    scale = 1.0
    if cfg.get("max_side_px") and max(info.width, info.height) > cfg["max_side_px"]:
        scale = cfg["max_side_px"] / max(info.width, info.height)
    # even sizes: the episode video is yuv420p
    width, height = 2 * round(info.width * scale / 2), 2 * round(info.height * scale / 2)
    limit = int(cfg["max_duration_s"] * info.fps) if cfg.get("max_duration_s") else None
    frames = []
    for k, frame in enumerate(video.iter_frames(path)):
        if limit is not None and k >= limit:
            break
        frames.append(frame if (width, height) == (info.width, info.height) else cv2.resize(frame, (width, height), interpolation=cv2.INTER_AREA))
    intrinsics = cfg.get("intrinsics")
    if intrinsics:
        K = np.array([[intrinsics["fx"], 0, intrinsics["cx"]], [0, intrinsics["fy"], intrinsics["cy"]], [0, 0, 1.0]])
        K = scale_intrinsics(K, width / info.width, height / info.height)
    else:
        K = intrinsics_from_fovy(width, height, default_fovy_deg)
    return np.stack(frames) if frames else np.zeros((0, height, width, 3), np.uint8), float(info.fps), K
