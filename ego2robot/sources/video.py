"""Path B source: a folder of plain videos with no annotations.

``sources.<name>: {adapter: video, path, task, intrinsics, distortion, camera_motion,
max_side_px, max_duration_s}``. Its episodes do not exist until the ``hands`` and ``segment`` stages
have run, so :func:`list_episodes` is empty and :func:`list_videos` names the inputs.

A video is never held in memory: :func:`open_video` describes it at the working size and
:meth:`SourceVideo.frames` decodes it afresh each time a stage goes over it (decoding at
640×360 costs ~2 ms a frame, holding a 10-minute video 12 GB).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ego2robot.errors import ConfigError, ShapeError
from ego2robot.geometry import lens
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


@dataclass(frozen=True)
class SourceVideo:
    """One raw video as the ``hands`` stage sees it: at the working size, cut at
    ``max_duration_s``, undistorted when the source names its lens, with the pinhole K of
    those frames. It holds no frames."""

    path: Path
    size: tuple[int, int]  # (width, height) at the working size, both even (the episode video is yuv420p)
    fps: float
    K: np.ndarray  # (3, 3) pinhole intrinsics of the frames :meth:`frames` yields
    limit: int | None  # frames kept (max_duration_s × fps), None for all
    undistort: lens.Undistortion | None = None  # recorded → pinhole at the working size

    def frames(self) -> Iterator[np.ndarray]:
        """A fresh decode: (H, W, 3) RGB uint8 frames at the working size, one at a time."""
        frames = video.resized(itertools.islice(video.iter_frames(self.path), self.limit), self.size)
        return frames if self.undistort is None else map(self.undistort.apply, frames)


def open_video(
    cfg: dict[str, Any], path: str | Path, default_fovy_deg: float, source: str = "<video source>"
) -> SourceVideo:
    """The working-size description of one video: the long side at most ``max_side_px``
    (area filter), K from ``intrinsics`` scaled to that size, or from ``default_fovy_deg``
    (a pinhole's, or an equidistant lens's for ``distortion.model: fisheye``); with a
    ``distortion``, the frames are undistorted at that size and K is the pinhole one."""
    path = Path(path)
    info = video.video_info(path)
    width, height = video.working_size(info.width, info.height, cfg.get("max_side_px"))
    limit = int(cfg["max_duration_s"] * info.fps) if cfg.get("max_duration_s") else None
    intrinsics, distortion = cfg.get("intrinsics"), cfg.get("distortion")
    if intrinsics:
        K = np.array([[intrinsics["fx"], 0, intrinsics["cx"]], [0, intrinsics["fy"], intrinsics["cy"]], [0, 0, 1.0]])
        K = scale_intrinsics(K, width / info.width, height / info.height)
    elif distortion and distortion["model"] == "fisheye":
        K = lens.equidistant_intrinsics(width, height, default_fovy_deg)
    else:
        K = intrinsics_from_fovy(width, height, default_fovy_deg)
    if not distortion:
        return SourceVideo(path, (width, height), float(info.fps), K, limit)
    undistort = lens_undistortion(distortion, K, (width, height), f"sources.{source}.distortion")
    return SourceVideo(path, (width, height), float(info.fps), undistort.K, limit, undistort)


def lens_undistortion(distortion: dict[str, Any], K: np.ndarray, size: tuple[int, int], key: str) -> lens.Undistortion:
    """The source's ``distortion`` option as maps at the working size (coefficients act on
    normalised coordinates, so they hold after K is rescaled); a bad option is a ConfigError."""
    model = distortion["model"]
    coeffs = distortion.get("coeffs")
    coeffs = np.zeros(4 if model == "fisheye" else 5) if coeffs is None else np.asarray(coeffs, float)
    try:
        return lens.undistortion(K, model, coeffs, size, float(distortion.get("balance", 0.0)))
    except (ShapeError, ValueError) as err:
        raise ConfigError(key, str(err)) from err


def read_video(cfg: dict[str, Any], path: str | Path, default_fovy_deg: float) -> tuple[np.ndarray, float, np.ndarray]:
    """(frames (T, H, W, 3) at the working size, fps, K at that size) of one short video, all
    in memory: for tests and short clips; the stages go through :func:`open_video`."""
    source = open_video(cfg, path, default_fovy_deg)
    frames = list(source.frames())
    width, height = source.size
    return np.stack(frames) if frames else np.zeros((0, height, width, 3), np.uint8), source.fps, source.K
