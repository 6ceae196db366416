"""EgoDex adapter: ``<N>.hdf5`` + ``<N>.mp4`` per episode, in task folders → episode folders.

Layouts (both found by walking ``path``, mixed roots allowed; see :func:`_walk`):

- flat, ``<path>/<task>/<N>.hdf5``: a sub-set copied without its part level; ids
  ``<task>--<N>``;
- release, ``<path>/<part>/<task>/<N>.hdf5`` (parts ``part1`` … ``part5``, ``test``,
  ``extra``, or any folder of task folders): the same ``<task>/<N>`` exists in several parts,
  so ids carry the part, ``<part>--<task>--<N>``.

Per file: ``transforms/<joint>`` (T, 4, 4) joint poses in the ARKit session frame (a
stationary frame on the ground, +y up, metres), ``transforms/camera`` (T, 4, 4)
camera-to-world with OpenCV camera axes (x right, y down, z forward) on the real files,
``camera/intrinsic`` (3, 3) at the video's resolution, ``confidences/<joint>`` (T,) in
(0, 1]. The 21 keypoints are ``<side>Hand`` (wrist) and the thumb/finger joints of
:data:`JOINTS` (the metacarpals are skipped), in OpenPose order. The video (1920×1080,
30 fps, MPEG-4 Part 2 on the files seen) has exactly T frames, frame i ↔ row i.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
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
from ego2robot.storage import workflow_path  # the path as the workflow names it (docs/storage.md)

LAYOUTS = ("<path>/<task>/<N>.hdf5 + <N>.mp4", "<path>/<part>/<task>/<N>.hdf5 + <N>.mp4")

_FINGERS = ("Index", "Middle", "Ring", "Little")
JOINTS: tuple[str, ...] = (
    "Hand",
    "ThumbKnuckle",
    "ThumbIntermediateBase",
    "ThumbIntermediateTip",
    "ThumbTip",
    *[f"{f}Finger{part}" for f in _FINGERS for part in ("Knuckle", "IntermediateBase", "IntermediateTip", "Tip")],
)

# The arm chain the segmenter draws (docs/visual.md): shoulder, upper arm (at the shoulder
# joint), forearm (at the elbow), then the wrist, which is the hand's keypoint 0.
ARM_CHAIN: tuple[str, ...] = ("Shoulder", "Arm", "Forearm", "Hand")

# The real files' camera is OpenCV-axed; ARKit's own (OpenGL) axes stay a fallback, and the
# data check (hands in front of the camera) decides, so a re-exported file cannot flip us.
CONVENTIONS = ("opencv", "opengl")


@dataclass(frozen=True)
class Episode:
    """One EgoDex episode on disk: ``<folder>/<stem>.hdf5``, whether the listing saw
    ``<stem>.mp4`` beside it, its task folder's name and its part (None in the flat layout).
    Paths are made on demand: building 680k ``Path`` objects was most of a full listing."""

    folder: Path
    stem: str
    has_video: bool
    task: str
    part: str | None

    @property
    def hdf5(self) -> Path:
        return self.folder / f"{self.stem}.hdf5"

    @property
    def video(self) -> Path | None:
        return self.folder / f"{self.stem}.mp4" if self.has_video else None


def _root(cfg: dict[str, Any]) -> Path:
    return source_root(cfg, "egodex")


def _index_key(stem: str) -> tuple[int, int, str]:
    # Numeric N in numeric order (2 before 10); any other stem after them, by name.
    return (0, int(stem), "") if stem.isdigit() else (1, 0, stem)


def _scan_task(folder: Path, task: str, part: str | None) -> list[Episode]:
    """The episodes of one task folder, from one ``os.scandir`` (no per-file stat or open:
    the full release has 338k episodes)."""
    with os.scandir(folder) as entries:
        names = {entry.name for entry in entries if not entry.name.startswith(".")}
    stems = sorted((n[: -len(".hdf5")] for n in names if n.endswith(".hdf5")), key=_index_key)
    return [Episode(folder, s, f"{s}.mp4" in names, task, part) for s in stems]


def _subfolders(folder: Path) -> list[os.DirEntry]:
    with os.scandir(folder) as entries:
        return sorted((e for e in entries if not e.name.startswith(".") and e.is_dir()), key=lambda e: e.name)


def _holds_hdf5(folder: str) -> bool:
    with os.scandir(folder) as entries:
        return any(e.name.endswith(".hdf5") and not e.name.startswith(".") for e in entries)


def _walk(root: Path) -> list[Episode]:
    """Every episode under ``root``. Each folder directly under ``root`` is classified on
    its own: one holding ``*.hdf5`` is a task folder (flat layout); otherwise its sub-folders
    holding ``*.hdf5`` are task folders of a part (release layout). ``*.hdf5`` directly in
    ``root`` belong to no task and are not episodes (point ``path`` one level up)."""
    episodes: list[Episode] = []
    for top in _subfolders(root):
        if _holds_hdf5(top.path):
            episodes += _scan_task(Path(top.path), top.name, None)
            continue
        for task in _subfolders(Path(top.path)):
            episodes += _scan_task(Path(task.path), task.name, top.name)
    return episodes


def episode_id(episode: Episode) -> str:
    """``<task>--<N>`` in the flat layout, ``<part>--<task>--<N>`` in the release layout."""
    parts = (episode.task, episode.stem) if episode.part is None else (episode.part, episode.task, episode.stem)
    return safe_id(*parts)


def _files(cfg: dict[str, Any]) -> dict[str, Episode]:
    out: dict[str, Episode] = {}
    for episode in _walk(_root(cfg)):
        name = episode_id(episode)
        if name in out:  # only possible with '--' in folder names; never merge two episodes
            raise InputError(episode.hdf5, f"episode id {name!r} is also that of {out[name].hdf5}")
        out[name] = episode
    return out


def list_episodes(cfg: dict[str, Any]) -> list[str]:
    return list(_files(cfg))


def episode_files(cfg: dict[str, Any]) -> dict[str, list[Path]]:
    return {name: [p for p in (e.hdf5, e.video) if p is not None] for name, e in _files(cfg).items()}


def _find(cfg: dict[str, Any], name: str) -> Episode:
    """The episode with id ``name``: straight from the id when its parts are plain folder
    names (so one ingest job does not walk 338k files), else from the full listing."""
    root = _root(cfg)
    pieces = name.split("--")
    if len(pieces) in (2, 3):
        *part, task, stem = pieces
        folder = root.joinpath(*part, task)
        candidate = Episode(folder, stem, True, task, part[0] if part else None)
        if candidate.hdf5.is_file() and episode_id(candidate) == name and _is_task_of(root, candidate):
            return candidate
    files = _files(cfg)
    if name not in files:
        raise InputError(root / name, "no such EgoDex episode")
    return files[name]


def _is_task_of(root: Path, episode: Episode) -> bool:
    # A direct hit must be what the walk would list: in the flat layout the task folder
    # holds .hdf5 files (it does), in the release layout the part folder must not.
    return episode.part is None or not _holds_hdf5(str(root / episode.part))


def _dataset(h5: h5py.File, path: Path, key: str, expected: tuple[int | None, ...]) -> np.ndarray:
    if key not in h5:
        raise InputError(path, f"missing key '{key}'")
    data = h5[key]
    if not isinstance(data, h5py.Dataset):
        raise InputError(path, f"'{key}' is not a dataset")
    check_shape(path, key, data.shape, expected, data.dtype.itemsize)
    return np.asarray(data[()], dtype=np.float64)


def _text(attrs: h5py.AttributeManager, key: str) -> str:
    """A text attribute, '' when absent; the string 'None' (how the release writes a
    missing ``llm_description2``) counts as absent."""
    value = attr_text(attrs[key]).strip() if key in attrs else ""
    return "" if value == "None" else value


def instruction(attrs: h5py.AttributeManager) -> str:
    """Apple's rule: a ``reversible`` episode (``llm_type``) shows one of two descriptions,
    ``llm_description`` when ``which_llm_description`` is ``'1'`` (a string, maybe bytes;
    absent = '1'), else ``llm_description2``; any other episode ``llm_description``. An
    empty or 'None' ``llm_description2`` falls back to ``llm_description``."""
    first = _text(attrs, "llm_description")
    if _text(attrs, "llm_type") == "reversible":
        which = _text(attrs, "which_llm_description") or "1"
        if which != "1":
            return _text(attrs, "llm_description2") or first
    return first


def _hands(h5: h5py.File, path: Path, n: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Per present side: (T, 21, 3) world keypoints (the joints' translations) and (T, 21)
    per-keypoint confidences (1 where the file has no ``confidences/<joint>``)."""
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
                if f"confidences/{side}{joint}" in h5
                else np.ones(n)
                for joint in JOINTS
            ],
            axis=1,
        ).astype(np.float32)
    return world, confidence


def _arms(h5: h5py.File, path: Path, n: int, sides: list[str]) -> dict[str, np.ndarray]:
    """Per side: (T, k, 3) world positions of the :data:`ARM_CHAIN` joints the file has
    (in chain order; a side with fewer than two of them is left out)."""
    arms = {}
    for side in sides:
        names = [j for j in ARM_CHAIN if f"transforms/{side}{j}" in h5]
        if len(names) >= 2:
            arms[side] = np.stack(
                [_dataset(h5, path, f"transforms/{side}{j}", (n, 4, 4))[:, :3, 3] for j in names], axis=1
            )
    return arms


def ingest(cfg: dict[str, Any], source: str, episode: str, out_dir: str | Path) -> None:
    entry = _find(cfg, episode)
    path, video = entry.hdf5, entry.hdf5.with_suffix(".mp4")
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
        world, confidence = _hands(h5, path, n)
        arms_world = _arms(h5, path, n, sorted(world))
        text = instruction(h5.attrs)
        task_attr = _text(h5.attrs, "task") or None
    if not world:
        raise InputError(path, "no hand transforms (expected transforms/leftHand or transforms/rightHand)")
    if n != video_frames:
        raise InputError(path, f"has {n} annotated frames but {video.name} has {video_frames}")
    if not np.isfinite(camera).all():
        raise InputError(path, "'transforms/camera' holds non-finite values")
    T_world_cam, convention = choose_camera_convention(path, camera, list(world.values()), CONVENTIONS)
    T_cam_world = invert_transform(T_world_cam)
    keypoints_cam, valid = {}, {}
    for side, points in world.items():
        keypoints_cam[side] = np.stack([transform_points(T, p) for T, p in zip(T_cam_world, points)])
        valid[side] = np.isfinite(keypoints_cam[side]).all(axis=(1, 2)) & (confidence[side][:, 0] > 0)
    arms_cam = {
        side: np.stack([transform_points(T, p) for T, p in zip(T_cam_world, chain)])
        for side, chain in arms_world.items()
    }
    meta = EpisodeMeta(
        source=source,
        episode=episode,
        fps=fps,
        width=width,
        height=height,
        num_frames=n,
        instruction=text,
        hands=sorted(world),
        K=K.tolist(),
        has_sensor_depth=False,
        camera_motion="source",
        provenance={
            "adapter": "egodex",
            "source_file": workflow_path(path),
            "video": str(video),
            "frame_range": [0, n],
            "camera_convention": convention,
            "task": task_attr,
            "part": entry.part,
        },
    )
    write_episode_folder(
        out_dir,
        meta,
        video,
        T_world_cam,
        keypoints_cam,
        valid,
        confidence={s: c.mean(axis=1) for s, c in confidence.items()},
        keypoint_confidence=confidence,
        max_side_px=cfg.get("max_side_px"),
        arm_joints_cam=arms_cam,
    )
