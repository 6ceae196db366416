"""ViTRA adapter: ``<path>/annotations/*.npy`` + ``<path>/videos/<video_name>.mp4``.

Each ``.npy`` is one episode, a pickled dict (read with the restricted unpickler of
:mod:`ego2robot.io.safe_pickle`, never plain pickle): ``extrinsics`` (T, 4, 4)
world-to-camera, ``intrinsics`` (3, 3), ``video_decode_frame`` (T,) frame indices into the
raw video, ``video_name``, ``anno_type`` (the primary hand), ``text`` / ``text_rephrase``
``{left|right: [(description, (start, end))]}``, and per hand ``left`` / ``right`` dicts with
``joints_camspace`` (T, 21, 3, OpenPose order), ``joints_worldspace`` and ``kept_frames``
(T, 1 where annotated).

The intrinsics are given at the capture resolution with the principal point at the image
centre, while the shipped videos are often resized: K is rescaled by
(W_video / 2cx, H_video / 2cy). The instruction is the primary hand's first description.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ego2robot.errors import InputError
from ego2robot.geometry.camera import invert_transform
from ego2robot.io.episode import EpisodeMeta
from ego2robot.io.safe_pickle import load_pickled_npy
from ego2robot.io.video import iter_frames
from ego2robot.sources.common import (
    check_shape,
    safe_id,
    source_root,
    validate_intrinsics,
    video_frame_count,
    write_episode_folder,
)


def _root(cfg: dict[str, Any]) -> Path:
    return source_root(cfg, "vitra", "annotations")


def _files(cfg: dict[str, Any]) -> dict[str, Path]:
    return {safe_id(p.stem): p for p in sorted((_root(cfg) / "annotations").glob("*.npy"))}


def list_episodes(cfg: dict[str, Any]) -> list[str]:
    return list(_files(cfg))


def episode_files(cfg: dict[str, Any]) -> dict[str, list[Path]]:
    # The annotation only: which video it cuts is written inside it (reading every pickle
    # to plan would cost more than it saves), and a shared source video is rarely edited.
    return {episode: [annotation] for episode, annotation in _files(cfg).items()}


def _array(info: dict, path: Path, key: str, expected: tuple[int | None, ...]) -> np.ndarray:
    node: Any = info
    for part in key.split("/"):
        if not isinstance(node, dict) or part not in node:
            raise InputError(path, f"missing key '{key}'")
        node = node[part]
    try:
        array = np.asarray(node, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(path, f"'{key}' is not numeric ({exc})") from exc
    check_shape(path, key, array.shape, expected)
    return array


def rescale_intrinsics(K: np.ndarray, width: int, height: int) -> np.ndarray:
    """K given at a capture size (2cx × 2cy) → K for a ``width`` × ``height`` video."""
    sx, sy = width / (2.0 * K[0, 2]), height / (2.0 * K[1, 2])
    return np.diag([sx, sy, 1.0]) @ K


def _instruction(info: dict) -> str:
    text = info.get("text") or {}
    primary = str(info.get("anno_type", "right"))
    for side in (primary, "right", "left"):
        entries = text.get(side) if isinstance(text, dict) else None
        if entries:
            return str(entries[0][0]).strip()
    return ""


def ingest(cfg: dict[str, Any], source: str, episode: str, out_dir: str | Path) -> None:
    files = _files(cfg)
    if episode not in files:
        raise InputError(_root(cfg) / "annotations" / episode, "no such ViTRA episode")
    path = files[episode]
    info = load_pickled_npy(path)
    if not isinstance(info, dict):
        raise InputError(path, f"expected a pickled dict, got {type(info).__name__}")
    extrinsics = _array(info, path, "extrinsics", (None, 4, 4))
    n = len(extrinsics)
    decode = _array(info, path, "video_decode_frame", (n,)).astype(np.int64)
    if n == 0 or (decode < 0).any() or (np.diff(decode) <= 0).any():
        raise InputError(path, "'video_decode_frame' must be increasing, non-negative frame indices")
    video_name = info.get("video_name")
    if not isinstance(video_name, str) or not video_name or "/" in video_name or video_name.startswith("."):
        raise InputError(path, f"'video_name' is not a plain file name: {video_name!r}")
    video = _root(cfg) / "videos" / f"{video_name}.mp4"
    width, height, fps, frames = video_frame_count(video)
    if decode[-1] >= frames:
        raise InputError(path, f"'video_decode_frame' reaches frame {decode[-1]}, {video.name} has {frames}")
    K = validate_intrinsics(path, rescale_intrinsics(_array(info, path, "intrinsics", (3, 3)), width, height), width, height)
    keypoints_cam, valid = {}, {}
    for side in ("left", "right"):
        if not isinstance(info.get(side), dict):
            continue
        joints = _array(info, path, f"{side}/joints_camspace", (n, 21, 3))
        kept = _array(info, path, f"{side}/kept_frames", (n,)) > 0
        if kept.any():
            keypoints_cam[side] = joints
            valid[side] = kept & np.isfinite(joints).all(axis=(1, 2))
    if not keypoints_cam:
        raise InputError(path, "no hand is annotated in any frame (kept_frames all 0)")
    wanted = set(decode.tolist())

    def frames_of_episode():
        for index, frame in enumerate(iter_frames(video)):
            if index in wanted:
                yield frame
            if index >= decode[-1]:
                break

    meta = EpisodeMeta(
        source=source, episode=episode, fps=fps, width=width, height=height, num_frames=n,
        instruction=_instruction(info), hands=sorted(keypoints_cam), K=K.tolist(), camera_motion="source",
        provenance={"adapter": "vitra", "source_file": str(path), "video": str(video),
                    "frame_range": [int(decode[0]), int(decode[-1]) + 1], "anno_type": str(info.get("anno_type", ""))},
    )  # fmt: skip
    write_episode_folder(out_dir, meta, frames_of_episode(), invert_transform(extrinsics), keypoints_cam, valid)
