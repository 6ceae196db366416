"""EgoDex adapter: ``<path>/<task>/<N>.hdf5`` + ``<N>.mp4`` → episode folders.

Per file: ``transforms/<joint>`` (T, 4, 4) joint poses in ARKit's world frame,
``transforms/camera`` (T, 4, 4) camera-to-world, ``camera/intrinsic`` (3, 3), optional
``confidences/<joint>`` (T,). The 21 keypoints are taken from ``<side>Hand`` (wrist) and
the thumb/finger joints listed in :data:`JOINTS`. The instruction is the root attribute
``llm_description`` (``llm_description2`` when ``llm_type`` is ``reversible`` and
``which_llm_description`` is 2). ARKit cameras look along −z with y up; the adapter checks
on the data which convention puts the hands in front of the camera and converts the
camera poses to OpenCV axes. Episode ids are ``<task>--<N>``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ego2robot.errors import InputError
from ego2robot.geometry.camera import invert_transform, transform_points
from ego2robot.io.episode import EpisodeMeta
from ego2robot.sources.common import (
    attr_text,
    check_shape,
    choose_camera_convention,
    safe_id,
    source_root,
    validate_intrinsics,
    video_frame_count,
    write_episode_folder,
)

_FINGERS = ("Index", "Middle", "Ring", "Little")
JOINTS: tuple[str, ...] = (
    "Hand",
    "ThumbKnuckle", "ThumbIntermediateBase", "ThumbIntermediateTip", "ThumbTip",
    *[f"{f}Finger{part}" for f in _FINGERS for part in ("Knuckle", "IntermediateBase", "IntermediateTip", "Tip")],
)  # fmt: skip


def _root(cfg: dict[str, Any]) -> Path:
    return source_root(cfg, "egodex")


def _files(cfg: dict[str, Any]) -> dict[str, Path]:
    root = _root(cfg)
    out = {}
    for task in sorted(p for p in root.iterdir() if p.is_dir()):
        for h5 in sorted(task.glob("*.hdf5"), key=lambda p: (len(p.stem), p.stem)):
            out[safe_id(task.name, h5.stem)] = h5
    return out


def list_episodes(cfg: dict[str, Any]) -> list[str]:
    return list(_files(cfg))


def episode_files(cfg: dict[str, Any]) -> dict[str, list[Path]]:
    return {episode: [p for p in (h5, h5.with_suffix(".mp4")) if p.exists()] for episode, h5 in _files(cfg).items()}


def _dataset(h5: h5py.File, path: Path, key: str, expected: tuple[int | None, ...]) -> np.ndarray:
    if key not in h5:
        raise InputError(path, f"missing key '{key}'")
    data = h5[key]
    if not isinstance(data, h5py.Dataset):
        raise InputError(path, f"'{key}' is not a dataset")
    check_shape(path, key, data.shape, expected, data.dtype.itemsize)
    return np.asarray(data[()], dtype=np.float64)


def _instruction(h5: h5py.File) -> str:
    attrs = h5.attrs
    key = "llm_description"
    if attr_text(attrs.get("llm_type", "")) == "reversible" and attr_text(attrs.get("which_llm_description", "1")) == "2":
        key = "llm_description2"
    return attr_text(attrs.get(key, attrs.get("llm_description", ""))).strip()


def ingest(cfg: dict[str, Any], source: str, episode: str, out_dir: str | Path) -> None:
    files = _files(cfg)
    if episode not in files:
        raise InputError(_root(cfg) / episode, "no such EgoDex episode")
    path = files[episode]
    video = path.with_suffix(".mp4")
    if not video.is_file():
        raise InputError(video, "video file missing beside its .hdf5")
    width, height, fps, video_frames = video_frame_count(video)
    try:
        h5 = h5py.File(path, "r")
    except OSError as exc:
        raise InputError(path, f"not a readable HDF5 file ({exc})") from exc
    with h5:
        camera = _dataset(h5, path, "transforms/camera", (None, 4, 4))
        n = len(camera)
        K = validate_intrinsics(path, _dataset(h5, path, "camera/intrinsic", (3, 3)), width, height)
        world: dict[str, np.ndarray] = {}
        confidence: dict[str, np.ndarray] = {}
        for side in ("left", "right"):
            if f"transforms/{side}Hand" not in h5:
                continue
            world[side] = np.stack(
                [_dataset(h5, path, f"transforms/{side}{joint}", (n, 4, 4))[:, :3, 3] for joint in JOINTS], axis=1
            )
            confidence[side] = np.stack(
                [
                    _dataset(h5, path, f"confidences/{side}{joint}", (n,))
                    if f"confidences/{side}{joint}" in h5 else np.ones(n)
                    for joint in JOINTS
                ],
                axis=1,
            ).astype(np.float32)
        instruction = _instruction(h5)
    if not world:
        raise InputError(path, "no hand transforms (expected transforms/leftHand or transforms/rightHand)")
    if n != video_frames:
        raise InputError(path, f"has {n} annotated frames but {video.name} has {video_frames}")
    if not np.isfinite(camera).all():
        raise InputError(path, "'transforms/camera' holds non-finite values")
    T_world_cam, convention = choose_camera_convention(path, camera, list(world.values()), ("opengl", "opencv"))
    T_cam_world = invert_transform(T_world_cam)
    keypoints_cam, valid = {}, {}
    for side, points in world.items():
        keypoints_cam[side] = np.stack([transform_points(T, p) for T, p in zip(T_cam_world, points)])
        valid[side] = np.isfinite(keypoints_cam[side]).all(axis=(1, 2)) & (confidence[side][:, 0] > 0)
    meta = EpisodeMeta(
        source=source, episode=episode, fps=fps, width=width, height=height, num_frames=n,
        instruction=instruction, hands=sorted(world), K=K.tolist(), has_sensor_depth=False,
        camera_motion="source",
        provenance={"adapter": "egodex", "source_file": str(path), "video": str(video),
                    "frame_range": [0, n], "camera_convention": convention},
    )  # fmt: skip
    write_episode_folder(
        out_dir, meta, video, T_world_cam, keypoints_cam, valid,
        confidence={s: c.mean(axis=1) for s, c in confidence.items()}, keypoint_confidence=confidence,
    )  # fmt: skip
