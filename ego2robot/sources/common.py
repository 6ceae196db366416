"""Shared pieces of the dataset adapters: ids, size guards, camera conventions, writing.

Every adapter ends in :func:`write_episode_folder`, so every source produces exactly the
same episode contract (see ``docs/data-format.md``).
"""

from __future__ import annotations

import hashlib
import re
import shutil
from collections.abc import Iterable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ego2robot.errors import ConfigError, InputError
from ego2robot.geometry.camera import invert_transform, scale_intrinsics
from ego2robot.io import episode as episode_io
from ego2robot.io import tables
from ego2robot.io.atomic import atomic_dir
from ego2robot.io.video import iter_frames, resized, video_info, working_size, write_video

MAX_ARRAY_BYTES = 4 << 30  # the most one dataset array may make a loader allocate
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")

# OpenCV camera axes from other conventions: R_world_cv = R_world_other · FLIP.
CAMERA_CONVENTIONS = {
    "opencv": np.diag([1.0, 1.0, 1.0]),
    "opengl": np.diag([1.0, -1.0, -1.0]),  # ARKit, OpenGL, MuJoCo: x right, y up, looking along −z
}


def source_root(cfg: dict[str, Any], adapter: str, required: str = "") -> Path:
    """The folder a source's ``path`` names (with ``required`` inside it), or a clear error."""
    if not cfg.get("path"):
        raise ConfigError(f"sources.<{adapter}>.path", f"an {adapter} source needs a path")
    root = Path(cfg["path"])
    if not (root / required).is_dir():
        raise InputError(root / required, f"{adapter} source folder not found")
    return root


def safe_id(*parts: str) -> str:
    """An episode id from file-name parts: characters outside ``[A-Za-z0-9._-]`` become
    ``_``; when that changed anything, a short hash of the original keeps ids distinct."""
    raw = "--".join(parts)
    cleaned = _UNSAFE.sub("_", raw).strip("._-") or "episode"
    if cleaned != raw:
        cleaned += "-" + hashlib.sha1(raw.encode()).hexdigest()[:6]
    return cleaned


def check_shape(
    path: Path, key: str, shape: tuple[int, ...], expected: tuple[int | None, ...], itemsize: int = 8
) -> None:
    """Raise an :class:`InputError` naming ``key`` when ``shape`` does not match
    ``expected`` (None = any length) or the array would be too large to load."""
    if len(shape) != len(expected) or any(e is not None and s != e for s, e in zip(shape, expected)):
        wanted = "(" + ", ".join("T" if e is None else str(e) for e in expected) + ")"
        raise InputError(path, f"'{key}' has shape {tuple(shape)}, expected {wanted}")
    if int(np.prod(shape, dtype=np.int64)) * itemsize > MAX_ARRAY_BYTES:
        raise InputError(path, f"'{key}' of shape {tuple(shape)} is larger than the {MAX_ARRAY_BYTES >> 30} GiB limit")


def choose_camera_convention(
    path: Path, T_world_cam_raw: np.ndarray, keypoints_world: list[np.ndarray], candidates: Iterable[str]
) -> tuple[np.ndarray, str]:
    """Camera-to-world poses in OpenCV axes, trying each convention in ``candidates`` and
    keeping the first under which the hands lie in front of the camera (median z > 0)."""
    points = [k.reshape(len(k), -1, 3) for k in keypoints_world if k is not None]
    for name in candidates:
        flip = np.eye(4)
        flip[:3, :3] = CAMERA_CONVENTIONS[name]
        T = T_world_cam_raw @ flip
        T_cam_world = invert_transform(T)
        zs = [np.einsum("tj,tkj->tk", T_cam_world[:, 2, :3], p) + T_cam_world[:, 2, 3][:, None] for p in points]
        z = np.concatenate([zz[np.isfinite(zz)] for zz in zs]) if zs else np.array([])
        if z.size and np.median(z) > 0:
            return T, name
    raise InputError(
        path, f"no camera convention among {list(candidates)} puts the hand keypoints in front of the camera"
    )


def validate_intrinsics(path: Path, K: np.ndarray, width: int, height: int) -> np.ndarray:
    """Check a 3×3 pinhole K against the image size; return it as float64."""
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or not np.isfinite(K).all():
        raise InputError(path, f"intrinsics must be a finite 3x3 matrix, got shape {K.shape}")
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    if not (fx > 0 and fy > 0 and 0 < cx < width and 0 < cy < height and fx < 100 * width and fy < 100 * height):
        raise InputError(
            path, f"implausible intrinsics fx={fx:g} fy={fy:g} cx={cx:g} cy={cy:g} for a {width}x{height} image"
        )
    return K


def at_working_size(meta: episode_io.EpisodeMeta, max_side_px: int | None) -> episode_io.EpisodeMeta:
    """``meta`` for the episode video at :func:`working_size`: width, height and K rescaled,
    and the source size recorded in ``provenance['source_size']``."""
    width, height = working_size(meta.width, meta.height, max_side_px)
    if (width, height) == (meta.width, meta.height):
        return meta
    K = scale_intrinsics(meta.intrinsics, width / meta.width, height / meta.height)
    provenance = {**meta.provenance, "source_size": [meta.width, meta.height]}
    return replace(meta, width=width, height=height, K=K.tolist(), provenance=provenance)


def write_episode_folder(
    out_dir: str | Path,
    meta: episode_io.EpisodeMeta,
    video: Path | Iterable[np.ndarray],
    T_world_cam: np.ndarray,
    keypoints_cam: dict[str, np.ndarray],
    valid: dict[str, np.ndarray],
    confidence: dict[str, np.ndarray] | None = None,
    keypoint_confidence: dict[str, np.ndarray] | None = None,
    max_side_px: int | None = None,
    arm_joints_cam: dict[str, np.ndarray] | None = None,
) -> None:
    """Write the standard episode folder atomically. ``video`` is a video file or an
    iterable of RGB frames at ``meta``'s size. Frames are streamed: decoded (or taken from
    the iterable), resized to :func:`working_size` for ``max_side_px`` and encoded one at a
    time, so memory does not grow with the episode's length. A video file already at that
    size in H.264 is copied as it is. ``meta`` is written with the working size and K.
    ``arm_joints_cam`` (side → (T, k, 3) camera-frame chain, shoulder first) goes to
    ``arms.npz`` where the source records the arm; the segmenter draws it."""
    source_meta = meta
    meta = at_working_size(meta, max_side_px)
    size = (meta.width, meta.height)
    with atomic_dir(out_dir) as tmp:
        if isinstance(video, Path) and meta is source_meta and _is_h264(video):
            shutil.copyfile(video, tmp / "rgb.mp4")
        else:
            if isinstance(video, Path):
                video = iter_frames(video)
            video = resized(video, size)
            written = write_video(tmp / "rgb.mp4", video, meta.fps)
            if written != meta.num_frames:
                raise InputError(
                    meta.provenance.get("source_file", out_dir), f"decoded {written} frames, expected {meta.num_frames}"
                )
        tables.write_table(tmp / "camera.parquet", tables.camera_table(T_world_cam, meta.fps))
        tables.write_table(
            tmp / "hands.parquet", tables.hands_table(keypoints_cam, valid, confidence, keypoint_confidence)
        )
        if arm_joints_cam:
            episode_io.write_npz(
                tmp / episode_io.ARM_JOINTS_FILE, **{s: np.asarray(a, np.float32) for s, a in arm_joints_cam.items()}
            )
        episode_io.write_meta(tmp, meta)


def _is_h264(path: Path) -> bool:
    import av

    with av.open(str(path)) as container:
        return container.streams.video[0].codec_context.name == "h264"


def video_frame_count(path: Path) -> tuple[int, int, float, int]:
    """(width, height, fps, frames) of a video file, with a clear error when unreadable."""
    info = video_info(path)
    return info.width, info.height, info.fps, info.num_frames


def attr_text(value: Any) -> str:
    """An HDF5/Zarr attribute as text (bytes are decoded)."""
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    if isinstance(value, np.ndarray) and value.shape == ():
        return attr_text(value.item())
    return str(value)
