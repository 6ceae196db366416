"""EgoVerse adapter: per-episode Zarr v3 stores, or the older LeRobot-v2-style layout.

Zarr layout (``<path>/<episode>.zarr/``), one array per key, time first:

- ``images.front_1`` (T, H, W, 3) uint8 — the ego camera frames
- ``left.obs_keypoints`` / ``right.obs_keypoints`` (T, 63) — 21 keypoints × xyz (metres),
  in the frame named by the source's ``keypoints_frame`` (``world`` = that of the head pose)
- ``left.obs_ee_pose`` / ``right.obs_ee_pose`` — not needed (we retarget from keypoints)
- ``obs_head_pose`` (T, 4, 4) or (T, 7) ``[x, y, z, qx, qy, qz, qw]`` — camera-to-world
- ``intrinsics`` (3, 3) array, or the root attribute ``intrinsics``
- ``timestamps`` (T,) seconds, optional; root attributes ``fps`` and ``total_frames``
- ``language_annotations``: a group with ``text`` (N,), ``start`` and ``end`` (N,) in
  seconds, or a root attribute list of ``{text, start, end}``

Arrays may be zero-padded past ``total_frames``: only the first ``total_frames`` rows are
used. When the declared fps disagrees with the timestamps by more than 1 %, the fps of
the timestamps wins (and the provenance records both). Hands whose keypoints are all zero
in a frame count as not annotated there.

LeRobot-v2 layout (``<path>/meta/info.json`` present): ``data/chunk-XXX/episode_NNNNNN.parquet``
with the same keys as columns (``left.obs_keypoints`` as 63-float lists, ``obs_head_pose``,
``timestamp``, ``task_index``), ``meta/tasks.jsonl`` for instructions, ``info.json``'s
``fps``, ``intrinsics`` and ``video_path`` template for ``images.front_1``.

Camera axes are checked on the data (hands in front of the camera) and converted to OpenCV.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
from scipy.spatial.transform import Rotation

from ego2robot.errors import InputError
from ego2robot.geometry.camera import invert_transform, transform_points
from ego2robot.io.episode import EpisodeMeta
from ego2robot.sources.common import (
    check_shape,
    choose_camera_convention,
    safe_id,
    source_root,
    validate_intrinsics,
    video_frame_count,
    write_episode_folder,
)  # fmt: skip

IMAGES = "images.front_1"


def _root(cfg: dict[str, Any]) -> Path:
    return source_root(cfg, "egoverse")


def _episodes(cfg: dict[str, Any]) -> dict[str, tuple[str, Path]]:
    root = _root(cfg)
    if (root / "meta" / "info.json").is_file():
        return {safe_id(p.stem): ("lerobot", p) for p in sorted(root.glob("data/chunk-*/episode_*.parquet"))}
    return {safe_id(p.stem): ("zarr", p) for p in sorted(root.glob("*.zarr")) if p.is_dir()}


def list_episodes(cfg: dict[str, Any]) -> list[str]:
    return list(_episodes(cfg))


def episode_files(cfg: dict[str, Any]) -> dict[str, list[Path]]:
    """Zarr: every file of the store (a chunk edited in place leaves the folder's time
    alone); LeRobot v2: the episode's table, its video(s) and the dataset's ``meta/``
    files ingest reads (intrinsics, tasks). The videos are listed in one walk, not one per
    episode."""
    root = _root(cfg)
    episodes = _episodes(cfg)
    videos: dict[str, list[Path]] = {}
    if any(kind == "lerobot" for kind, _ in episodes.values()):
        for video in sorted(root.glob("videos/*/*/episode_*.mp4")):
            videos.setdefault(video.stem, []).append(video)
    meta = [p for p in (root / "meta" / "info.json", root / "meta" / "tasks.jsonl") if p.is_file()]
    out = {}
    for episode, (kind, path) in episodes.items():
        if kind == "zarr":
            out[episode] = sorted(p for p in path.rglob("*") if p.is_file())
        else:
            out[episode] = [path, *videos.get(path.stem, []), *meta]
    return out


def head_pose_matrices(path: Path, pose: np.ndarray) -> np.ndarray:
    """(T, 4, 4) from (T, 4, 4) or (T, 7) ``[x, y, z, qx, qy, qz, qw]`` head poses."""
    if pose.ndim == 3 and pose.shape[1:] == (4, 4):
        return pose
    if pose.ndim == 2 and pose.shape[1] == 7:
        quat = pose[:, 3:]
        norms = np.linalg.norm(quat, axis=1)
        if not (norms > 1e-6).all():
            raise InputError(path, "'obs_head_pose' holds zero quaternions")
        out = np.tile(np.eye(4), (len(pose), 1, 1))
        out[:, :3, :3] = Rotation.from_quat(quat / norms[:, None]).as_matrix()
        out[:, :3, 3] = pose[:, :3]
        return out
    raise InputError(path, f"'obs_head_pose' has shape {pose.shape}, expected (T, 4, 4) or (T, 7)")


def resolve_fps(declared: float | None, timestamps: np.ndarray | None) -> tuple[float, float | None]:
    """The fps to use and the declared one when the timestamps overrule it."""
    measured = None
    if timestamps is not None and len(timestamps) > 2:
        steps = np.diff(timestamps)
        steps = steps[steps > 0]
        if len(steps):
            measured = 1.0 / float(np.median(steps))
    if declared and (measured is None or abs(measured - declared) <= 0.01 * declared):
        return float(declared), None
    if measured is None:
        raise ValueError("neither a declared fps nor usable timestamps")
    return measured, (float(declared) if declared else None)


def _hands(path: Path, arrays: dict[str, np.ndarray | None], n: int) -> dict[str, np.ndarray]:
    out = {}
    for side in ("left", "right"):
        values = arrays.get(f"{side}.obs_keypoints")
        if values is None:
            continue
        check_shape(path, f"{side}.obs_keypoints", values.shape, (n, 63))
        out[side] = values.reshape(n, 21, 3).astype(np.float64)
    if not out:
        raise InputError(path, "missing key 'left.obs_keypoints' and 'right.obs_keypoints'")
    return out


def _instruction_at(annotations: list[tuple[str, float, float]], duration: float) -> str:
    """The annotation covering most of the episode (the first one on a tie)."""
    if not annotations:
        return ""
    overlap = [max(0.0, min(end, duration) - max(start, 0.0)) for _, start, end in annotations]
    return annotations[int(np.argmax(overlap))][0].strip()


def _read_zarr(path: Path) -> dict[str, Any]:
    import zarr

    try:
        group = zarr.open_group(str(path), mode="r")
    except Exception as exc:  # zarr raises several types for a broken store
        raise InputError(path, f"not a readable Zarr store ({exc.__class__.__name__}: {exc})") from exc
    attrs = dict(group.attrs)
    keys = set(group.array_keys())
    if IMAGES not in keys:
        raise InputError(path, f"missing key '{IMAGES}'")
    images = group[IMAGES]
    check_shape(path, IMAGES, images.shape, (None, None, None, 3), 1)
    total = int(attrs.get("total_frames", images.shape[0]))
    if not 0 < total <= images.shape[0]:
        raise InputError(path, f"total_frames={total} but '{IMAGES}' has {images.shape[0]} rows")

    def rows(key: str) -> np.ndarray | None:
        if key not in keys:
            return None
        array = group[key]
        check_shape(path, key, array.shape, (None,) * len(array.shape), array.dtype.itemsize)
        return np.asarray(array[:total], dtype=np.float64)

    arrays = {key: rows(key) for key in ("left.obs_keypoints", "right.obs_keypoints", "obs_head_pose", "timestamps")}
    if "intrinsics" in keys:
        intrinsics = np.asarray(group["intrinsics"][...], dtype=np.float64)
    elif "intrinsics" in attrs:
        intrinsics = np.asarray(attrs["intrinsics"], dtype=np.float64)
    else:
        raise InputError(path, "missing key 'intrinsics'")
    annotations = []
    if "language_annotations" in set(group.group_keys()):
        lang = group["language_annotations"]
        texts = [t.decode() if isinstance(t, bytes) else str(t) for t in np.asarray(lang["text"][...]).tolist()]
        annotations = list(zip(texts, np.asarray(lang["start"][...], float), np.asarray(lang["end"][...], float)))
    elif isinstance(attrs.get("language_annotations"), list):
        annotations = [(str(a["text"]), float(a["start"]), float(a["end"])) for a in attrs["language_annotations"]]
    frames = (np.asarray(images[t]) for t in range(total))
    return {"n": total, "arrays": arrays, "intrinsics": intrinsics, "fps": attrs.get("fps"), "annotations": annotations,
            "frames": frames, "size": (images.shape[2], images.shape[1]), "video": None}  # fmt: skip


def _read_lerobot(root: Path, path: Path) -> dict[str, Any]:
    info = json.loads((root / "meta" / "info.json").read_text())
    try:
        table = pq.read_table(path)
    except Exception as exc:
        raise InputError(path, f"not a readable Parquet file ({exc})") from exc
    n = table.num_rows
    arrays: dict[str, np.ndarray | None] = {}
    for key in ("left.obs_keypoints", "right.obs_keypoints", "obs_head_pose", "timestamp"):
        if key in table.column_names:
            arrays[key] = np.asarray(table.column(key).to_pylist(), dtype=np.float64)
    arrays["timestamps"] = arrays.pop("timestamp", None)
    if "intrinsics" not in info:
        raise InputError(root / "meta" / "info.json", "missing key 'intrinsics'")
    index = int(path.stem.split("_")[-1])
    chunk = index // int(info.get("chunks_size", 1000))
    template = info.get("video_path", "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4")
    video = root / template.format(episode_chunk=chunk, video_key=f"observation.{IMAGES}", episode_index=index)
    if not video.is_file():
        video = root / template.format(episode_chunk=chunk, video_key=IMAGES, episode_index=index)
    tasks = {}
    if (root / "meta" / "tasks.jsonl").is_file():
        for line in (root / "meta" / "tasks.jsonl").read_text().splitlines():
            if line.strip():
                entry = json.loads(line)
                tasks[int(entry["task_index"])] = str(entry["task"])
    task = ""
    if "task_index" in table.column_names and n:
        task = tasks.get(int(table.column("task_index")[0].as_py()), "")
    width, height, _fps, frames = video_frame_count(video)
    if frames != n:
        raise InputError(video, f"has {frames} frames, {path.name} has {n} rows")
    return {"n": n, "arrays": arrays, "intrinsics": np.asarray(info["intrinsics"], dtype=np.float64),
            "fps": info.get("fps"), "annotations": [(task, 0.0, float("inf"))] if task else [],
            "frames": None, "size": (width, height), "video": video}  # fmt: skip


def ingest(cfg: dict[str, Any], source: str, episode: str, out_dir: str | Path) -> None:
    episodes = _episodes(cfg)
    if episode not in episodes:
        raise InputError(_root(cfg) / episode, "no such EgoVerse episode")
    layout, path = episodes[episode]
    data = _read_zarr(path) if layout == "zarr" else _read_lerobot(_root(cfg), path)
    n, arrays = data["n"], data["arrays"]
    width, height = data["size"]
    K = validate_intrinsics(path, data["intrinsics"], width, height)
    if arrays.get("obs_head_pose") is None:
        raise InputError(path, "missing key 'obs_head_pose'")
    head = head_pose_matrices(path, arrays["obs_head_pose"])
    if not np.isfinite(head).all():
        raise InputError(path, "'obs_head_pose' holds non-finite values")
    try:
        fps, declared = resolve_fps(data["fps"], arrays.get("timestamps"))
    except ValueError as exc:
        raise InputError(path, str(exc)) from exc
    hands = _hands(path, arrays, n)
    annotated = {side: np.isfinite(kp).all(axis=(1, 2)) & (np.abs(kp).sum(axis=(1, 2)) > 0) for side, kp in hands.items()}
    if cfg.get("keypoints_frame", "world") == "world":
        world = {side: np.where(annotated[side][:, None, None], kp, np.nan) for side, kp in hands.items()}
        T_world_cam, convention = choose_camera_convention(path, head, list(world.values()), ("opencv", "opengl"))
        T_cam_world = invert_transform(T_world_cam)
        keypoints_cam = {s: np.stack([transform_points(T, p) for T, p in zip(T_cam_world, kp)]) for s, kp in world.items()}
    else:
        keypoints_cam = hands
        convention = "opencv"
        T_world_cam = head
    present = {side: annotated[side] for side in hands if annotated[side].any()}
    if not present:
        raise InputError(path, "no hand keypoints in any frame")
    meta = EpisodeMeta(
        source=source, episode=episode, fps=fps, width=width, height=height, num_frames=n,
        instruction=_instruction_at(data["annotations"], n / fps), hands=sorted(present), K=K.tolist(),
        camera_motion="source",
        provenance={"adapter": "egoverse", "layout": layout, "source_file": str(path), "frame_range": [0, n],
                    "camera_convention": convention, "declared_fps": declared},
    )  # fmt: skip
    video = data["video"] if data["video"] is not None else data["frames"]
    write_episode_folder(out_dir, meta, video, T_world_cam, {s: keypoints_cam[s] for s in present}, present)
