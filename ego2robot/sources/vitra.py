"""ViTRA adapter: per-episode pickled ``.npy`` annotations + the raw videos they cut.

Layouts under ``path`` (both may be present):

- VITRA-1M, as microsoft/VITRA ships it (``data/data.md``, ``readme.md``):
  ``Annotation/<dataset>/episodic_annotations/<Prefix>_<video>_ep_<NNNNNN>.npy`` beside
  ``Annotation/<dataset>/episode_frame_index.npz`` (a training index, not read here), with
  ``<dataset>`` one of ``ego4d_cooking_and_cleaning``, ``ego4d_other``, ``egoexo4d``,
  ``epic``, ``ssv2`` (or your own), and ``Metadata/`` accepted for ``Annotation/`` (the name
  data.md's download section uses). ``<Prefix>`` (``Ego4D``, ``EgoExo4D``, ``epic``,
  ``somethingsomethingv2``: the file name up to its first ``_``, which is how VITRA's own
  loader tells the source) picks where the video is, see :func:`video_candidates`. Ids are
  ``<dataset>--<file stem>``.
- flat: ``annotations/*.npy`` + ``videos/<video_name>.mp4``; ids are the file stems.

Each ``.npy`` is one episode, a pickled dict (read with the restricted unpickler of
:mod:`ego2robot.io.safe_pickle`, never plain pickle): ``extrinsics`` (T, 4, 4)
world-to-camera (OpenCV axes), ``intrinsics`` (3, 3) at the original video's resolution
(principal point at the image centre, so that size is 2cx × 2cy), ``video_decode_frame``
(T,) indices into the raw video (from 0), ``video_name``, ``anno_type`` (the primary hand),
``text`` ``{left|right: [(description, (start, end))]}``, ``text_rephrase``
``{left|right: [([rephrasings], (start, end))]}``, and per hand ``left`` / ``right`` dicts
with ``joints_camspace`` (T, 21, 3, OpenPose order), ``joints_worldspace`` and
``kept_frames`` (T, 1 where reconstructed).

Ego4D and EgoExo4D annotations are made on *undistorted* frames (VITRA's
``data/preprocessing/undistort_video*.py``); their raw downloads are fisheye, so their
videos are read only from the folders named in ``undistorted_videos`` and an episode
without one fails in one line. EPIC-KITCHENS and SSv2 videos are used as downloaded.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ego2robot.errors import ConfigError, InputError
from ego2robot.geometry.camera import invert_transform
from ego2robot.io.episode import EpisodeMeta
from ego2robot.io.safe_pickle import load_pickled_npy
from ego2robot.io.video import iter_frames_at
from ego2robot.sources.common import (
    check_shape,
    safe_id,
    source_root,
    validate_intrinsics,
    video_frame_count,
    write_episode_folder,
)
from ego2robot.storage import workflow_path  # the path as the workflow names it (docs/storage.md)

LAYOUTS = (
    "<path>/Annotation/<dataset>/episodic_annotations/<dataset>_<video>_ep_<NNNNNN>.npy + the dataset's videos",
    "<path>/annotations/*.npy + <path>/videos/<video_name>.mp4",
)
ANNOTATION_FOLDERS = ("Annotation", "Metadata")

# File-name prefix (lower case) → the dataset kind that options are keyed by.
KINDS = {"ego4d": "ego4d", "egoexo4d": "egoexo4d", "epic": "epic", "somethingsomethingv2": "ssv2", "ssv2": "ssv2"}
UNDISTORTED = ("ego4d", "egoexo4d")  # annotated on undistorted frames: raw videos are wrong
# VITRA's readme layout: Data_root/Video/<X>_root/<video_name>.<ext>.
DEFAULT_VIDEO_DIRS = {"epic": "Video/Epic-Kitchen_root", "ssv2": "Video/Somethingsomething-v2_root"}
_EXTENSIONS = {"ego4d": (".mp4",), "egoexo4d": (".mp4",), "epic": (".MP4", ".mp4"), "ssv2": (".webm", ".mp4")}
_ANY_EXTENSION = (".mp4", ".MP4", ".webm", ".mkv")


@dataclass(frozen=True)
class Annotation:
    """One episode's ``.npy`` and its VITRA-1M dataset folder (None in the flat layout)."""

    path: Path
    dataset: str | None

    @property
    def prefix(self) -> str:
        return self.path.stem.split("_", 1)[0]

    @property
    def kind(self) -> str:
        return KINDS.get(self.prefix.lower(), self.prefix.lower())


def _root(cfg: dict[str, Any]) -> Path:
    return source_root(cfg, "vitra")


def _npy_files(folder: Path) -> list[Path]:
    # One os.scandir per folder: VITRA-1M has about a million episodes.
    with os.scandir(folder) as entries:
        return [
            folder / n
            for n in sorted(e.name for e in entries if e.name.endswith(".npy") and not e.name.startswith("."))
        ]


def _walk(root: Path) -> list[Annotation]:
    out: list[Annotation] = []
    if (root / "annotations").is_dir():
        out += [Annotation(p, None) for p in _npy_files(root / "annotations")]
    for top in ANNOTATION_FOLDERS:
        if not (root / top).is_dir():
            continue
        with os.scandir(root / top) as entries:
            datasets = sorted(e.name for e in entries if not e.name.startswith(".") and e.is_dir())
        for dataset in datasets:
            labels = root / top / dataset / "episodic_annotations"
            if labels.is_dir():
                out += [Annotation(p, dataset) for p in _npy_files(labels)]
    return out


def episode_id(annotation: Annotation) -> str:
    """``<dataset>--<stem>`` in VITRA-1M (unique across datasets), ``<stem>`` in the flat layout."""
    stem = annotation.path.stem
    return safe_id(stem) if annotation.dataset is None else safe_id(annotation.dataset, stem)


def _files(cfg: dict[str, Any]) -> dict[str, Annotation]:
    out: dict[str, Annotation] = {}
    for annotation in _walk(_root(cfg)):
        name = episode_id(annotation)
        if name in out:  # e.g. the same dataset under Annotation/ and Metadata/
            raise InputError(annotation.path, f"episode id {name!r} is also that of {out[name].path}")
        out[name] = annotation
    return out


def list_episodes(cfg: dict[str, Any]) -> list[str]:
    return list(_files(cfg))


def episode_files(cfg: dict[str, Any]) -> dict[str, list[Path]]:
    # The annotation only: which video it cuts is written inside it (reading every pickle
    # to plan would cost more than it saves), and a shared source video is rarely edited.
    return {episode: [a.path] for episode, a in _files(cfg).items()}


def _find(cfg: dict[str, Any], name: str) -> Annotation:
    """The annotation of episode ``name``, straight from the id when it maps to a file
    (one ingest job must not list a million files), else from the full listing."""
    root = _root(cfg)
    pieces = name.split("--")
    candidates = []
    if len(pieces) == 1:
        candidates.append(Annotation(root / "annotations" / f"{name}.npy", None))
    elif len(pieces) == 2:
        dataset, stem = pieces
        candidates += [
            Annotation(root / top / dataset / "episodic_annotations" / f"{stem}.npy", dataset)
            for top in ANNOTATION_FOLDERS
        ]
    hits = [a for a in candidates if a.path.is_file() and episode_id(a) == name]
    if len(hits) == 1:
        return hits[0]
    files = _files(cfg)
    if name not in files:
        raise InputError(root / name, "no such ViTRA episode")
    return files[name]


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
    """The primary hand's (``anno_type``) first ``text`` description, as VITRA's loader
    takes it (``text[anno_type][0][0]``); the other hand's when the primary has none."""
    text = info.get("text") or {}
    primary = str(info.get("anno_type", "right"))
    for side in (primary, "right", "left"):
        entries = text.get(side) if isinstance(text, dict) else None
        if entries:
            return str(entries[0][0]).strip()
    return ""


def _option_folder(root: Path, folder: str) -> Path:
    # Relative folders are taken inside the source's path, like the default Video/<X>_root.
    return root / Path(folder).expanduser()


def video_folder(cfg: dict[str, Any], source: str, annotation: Annotation) -> Path:
    """The folder holding the videos of a VITRA-1M episode: ``undistorted_videos.<kind>``
    for Ego4D / EgoExo4D (required), else ``videos.<kind>``, else VITRA's default
    ``<path>/Video/<X>_root`` (``Epic-Kitchen_root``, ``Somethingsomething-v2_root``,
    ``<Prefix>_root`` for other datasets)."""
    root = _root(cfg)
    videos = cfg.get("videos") or {}
    for kind in UNDISTORTED:
        if kind in videos:
            raise ConfigError(
                f"sources.{source}.videos.{kind}",
                f"{kind} videos must be undistorted: name their folder in sources.{source}.undistorted_videos.{kind}",
            )
    kind = annotation.kind
    if kind in UNDISTORTED:
        folder = (cfg.get("undistorted_videos") or {}).get(kind)
        if not folder:
            raise InputError(
                annotation.path,
                f"{annotation.prefix} annotations assume undistorted frames: set sources.{source}.undistorted_videos.{kind}"
                " to the folder of videos undistorted with VITRA's data/preprocessing/undistort_video*.py",
            )
        return _option_folder(root, folder)
    return _option_folder(root, videos.get(kind) or DEFAULT_VIDEO_DIRS.get(kind, f"Video/{annotation.prefix}_root"))


def video_candidates(folder: Path, video_name: str, kind: str) -> list[Path]:
    """Where a dataset's video may be, in order: ``<folder>/<video_name><ext>`` with the
    dataset's extensions (Ego4D/EgoExo4D ``.mp4``, EPIC ``.MP4``, SSv2 ``.webm``), and for
    EPIC-KITCHENS also its own download layout ``<folder>/<Pxx>/videos/<video_name>.MP4``."""
    extensions = _EXTENSIONS.get(kind, _ANY_EXTENSION)
    out = [folder / f"{video_name}{ext}" for ext in extensions]
    if kind == "epic":
        out += [folder / video_name.split("_", 1)[0] / "videos" / f"{video_name}{ext}" for ext in extensions]
    return out


def _video(cfg: dict[str, Any], source: str, annotation: Annotation, video_name: str) -> Path:
    if annotation.dataset is None:
        return _root(cfg) / "videos" / f"{video_name}.mp4"
    candidates = video_candidates(video_folder(cfg, source, annotation), video_name, annotation.kind)
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    what = "undistorted video" if annotation.kind in UNDISTORTED else "video"
    raise InputError(annotation.path, f"{what} {video_name!r} not found (looked for {', '.join(map(str, candidates))})")


def ingest(cfg: dict[str, Any], source: str, episode: str, out_dir: str | Path) -> None:
    annotation = _find(cfg, episode)
    path = annotation.path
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
    video = _video(cfg, source, annotation, video_name)
    width, height, video_fps, frames = video_frame_count(video)
    if decode[-1] >= frames:
        raise InputError(path, f"'video_decode_frame' reaches frame {decode[-1]}, {video.name} has {frames}")
    K = validate_intrinsics(
        path, rescale_intrinsics(_array(info, path, "intrinsics", (3, 3)), width, height), width, height
    )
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
    # Episodes that take every s-th frame of the video play at video_fps / s.
    step = float(np.median(np.diff(decode))) if n > 1 else 1.0
    meta = EpisodeMeta(
        source=source,
        episode=episode,
        fps=video_fps / step,
        width=width,
        height=height,
        num_frames=n,
        instruction=_instruction(info),
        hands=sorted(keypoints_cam),
        K=K.tolist(),
        camera_motion="source",
        provenance={
            "adapter": "vitra",
            "source_file": workflow_path(path),
            "video": str(video),
            "frame_range": [int(decode[0]), int(decode[-1]) + 1],
            "decode_step": step,
            "anno_type": str(info.get("anno_type", "")),
            "dataset": annotation.dataset,
            "undistorted": annotation.dataset is not None and annotation.kind in UNDISTORTED,
        },
    )
    write_episode_folder(
        out_dir,
        meta,
        iter_frames_at(video, decode.tolist()),
        invert_transform(extrinsics),
        keypoints_cam,
        valid,
        max_side_px=cfg.get("max_side_px"),
    )
