"""EgoVerse adapter: one Zarr v3 store per recorded episode → standard episode folders.

The format (GaTech-RL2/EgoVerse ``CONTRIBUTING_DATA.md``, ``schema/episode_v3.yaml``,
``zarr_writer.py``; see ``docs/sources.md``):

- ``<path>/**/<episode_hash>.zarr/``: a Zarr v3 group; axis 0 of every array is the frame.
  Arrays may be zero-padded past ``attrs["total_frames"]`` (writers pad to a multiple of
  100): only rows ``[0, total_frames)`` are data.
- ``images.front_1`` (T,) variable-length bytes: one RGB JPEG per frame.
- ``obs_head_pose`` (T, 7) ``[x, y, z, qw, qx, qy, qz]``: the camera's pose in the SLAM
  world frame (camera-to-world), camera axes x right, y down, z forward (OpenCV's).
- ``left.obs_keypoints`` / ``right.obs_keypoints`` (T, 63): 21 points × xyz, world metres.
  The point order depends on the data's vintage (:data:`KEYPOINT_ORDERS`). A missing hand
  is all zeros, rows of 1e9 (Aria's sentinel) or NaN, and ``obs_frame_valid`` may mark it.
- ``obs_rgb_timestamps_ns`` (T,) int64 UTC nanoseconds; root attribute ``fps``.
- ``annotations`` (N,) variable-length bytes, each UTF-8 JSON
  ``{"text", "start_idx", "end_idx"}`` in frames, ``end_idx`` exclusive: one episode each.
- Intrinsics: ``attrs["intrinsics"] = {camera: 3×4 [K|0]}``, or v3.1's
  ``attrs["calibration"]["cameras"][camera]["K"]``; older stores carry none and the official
  code uses per-embodiment constants (:data:`CONSTANT_INTRINSICS`).

The legacy LeRobot export (``aria_to_lerobot.py``) is refused: see :func:`refuse_lerobot`.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ego2robot.errors import InputError
from ego2robot.geometry.camera import invert_transform, scale_intrinsics
from ego2robot.io.episode import EpisodeMeta
from ego2robot.sources.common import (
    attr_text,
    check_shape,
    safe_id,
    source_root,
    validate_intrinsics,
    write_episode_folder,
)
from ego2robot.storage import workflow_path  # the path as the workflow names it (docs/storage.md)

LAYOUTS = ("<path>/**/<episode_hash>.zarr/ (EgoVerse Zarr v3 episode stores, folders walked)",)
IMAGES = "images.front_1"
CAMERA = "front_1"
HEAD_POSE = "obs_head_pose"
TIMESTAMPS = "obs_rgb_timestamps_ns"
ANNOTATIONS = "annotations"
SIDES = ("left", "right")
# Coordinates at or above this magnitude are a missing-hand marker (Aria writes 1e9), never
# a position in metres.
SENTINEL = 1e8
# Declared fps and the timestamps' rate may differ this much before the timestamps win.
FPS_TOLERANCE = 0.01
FRAMES_PER_READ = 16  # JPEGs fetched per zarr read: bounded memory, few store round trips
SEGMENT_ID = re.compile(r"(?P<store>.+)--seg(?P<index>\d{3,})")

# Intrinsics of stores that carry none, as the official code hard-codes them per embodiment:
# (fx, fy, cx, cy) at (width, height). Scale's size is not stated there; its principal point
# puts it at 640×480.
CONSTANT_INTRINSICS: dict[str, tuple[tuple[float, float, float, float], tuple[int, int]]] = {
    "aria": ((266.5086, 266.5086, 320.0, 240.0), (640, 480)),
    "mecka": ((752.47 * 640 / 1920, 753.00 * 360 / 1080, 961.82 / 3, 553.25 / 3), (640, 360)),
    "scale": ((214.134, 256.968, 324.593, 260.146), (640, 480)),
}

# For each of our 21 slots (OpenPose order: 0 wrist, 1–4 thumb CMC→tip, 5–8 index MCP→tip,
# 9–12 middle, 13–16 ring, 17–20 little), the source point it is read from.
IDENTITY = tuple(range(21))
# Aria MPS raw layout: 0–4 fingertips thumb→little, 5 wrist, 6–7 thumb intermediate/distal
# (= MCP, IP), 8–10 index proximal/intermediate/distal (= MCP, PIP, DIP), 11–13 middle,
# 14–16 ring, 17–19 little, 20 palm centre. Slot 1 (thumb CMC) has no Aria point: None,
# estimated by :func:`to_openpose`; the palm centre is not used.
ARIA_TO_OPENPOSE = (5, None, 6, 7, 0, 8, 9, 10, 1, 11, 12, 13, 2, 14, 15, 16, 3, 17, 18, 19, 4)
KEYPOINT_ORDERS: dict[str, tuple[int | None, ...]] = {
    "mano": IDENTITY,  # the current spec: MANO joints in OpenPose order
    "mediapipe": IDENTITY,  # MediaPipe's 21 landmarks are in OpenPose order
    "aria": ARIA_TO_OPENPOSE,
}
ARIA_ESTIMATED_SLOTS = (1,)
# Where the thumb CMC sits on the wrist → thumb MCP segment, for Aria raw data (a
# midpoint: anatomically the CMC lies between them; only slots 0, 4, 8, 12 feed the gripper).
THUMB_CMC_FRACTION = 0.5


@dataclass(frozen=True)
class Segment:
    """Frames ``[start, end)`` of a store as one episode; ``index`` is the annotation's
    position in ``annotations`` (None: the whole store, no annotations)."""

    index: int | None
    start: int
    end: int
    text: str


# --- listing -------------------------------------------------------------------------------


def _root(cfg: dict[str, Any]) -> Path:
    return source_root(cfg, "egoverse")


def refuse_lerobot(path: Path) -> None:
    """The legacy LeRobot export (``aria_to_lerobot.py``: ``observations.images.front_img_1``,
    ``observations.state.ee_pose`` camera-frame xyz + yaw/pitch/roll, ``actions_cartesian``)
    is refused: it has no hand keypoints (the action stage measures the gripper width from
    thumb and finger tips), no intrinsics (rendering projects the robot into the frame) and
    no head pose (the robot base is placed in the world frame)."""
    raise InputError(
        path,
        "a legacy EgoVerse LeRobot export (aria_to_lerobot.py) is not readable: it has no hand keypoints "
        "(gripper width), no camera intrinsics and no head pose; use the Zarr v3 episode stores",
    )


def _stores(cfg: dict[str, Any]) -> dict[str, Path]:
    """Store id (the path below the source root, ``.zarr`` dropped, parts joined by
    ``--``) → store folder, from one walk that does not descend into the stores."""
    root = _root(cfg)
    stores: dict[str, Path] = {}
    for folder, dirs, _files in os.walk(root):
        here = Path(folder)
        if "meta" in dirs and (here / "meta" / "info.json").is_file() and "data" in dirs:
            refuse_lerobot(here / "meta" / "info.json")
        for name in sorted(d for d in dirs if d.endswith(".zarr")):
            relative = (here / name).relative_to(root).with_suffix("")
            stores[safe_id(*relative.parts)] = here / name
        dirs[:] = sorted(d for d in dirs if not d.endswith(".zarr") and not d.startswith("."))
    return dict(sorted(stores.items()))


@dataclass(frozen=True)
class Store:
    """An opened store: its folder, Zarr group, array names (listed once: each listing
    walks the store), root attributes and ``total_frames``, the episode's length."""

    path: Path
    group: Any
    keys: frozenset[str]
    attrs: dict[str, Any]
    total: int


def open_store(path: Path) -> Store:
    import zarr

    try:
        group = zarr.open_group(str(path), mode="r", zarr_format=3)
        keys = frozenset(group.array_keys())
    except Exception as exc:  # zarr raises several types for a broken store
        raise InputError(path, f"not a readable Zarr v3 store ({exc.__class__.__name__}: {exc})") from exc
    attrs = dict(group.attrs)
    total = attrs.get("total_frames")
    if isinstance(total, bool) or not isinstance(total, int) or total < 1:
        raise InputError(path, f"attribute 'total_frames' must be a positive integer, got {total!r}")
    return Store(path, group, keys, attrs, total)


def read_annotations(store: Store, end: str = "exclusive") -> list[Segment]:
    """The ``annotations`` spans as frame ranges ``[start, end)``. ``end="inclusive"`` reads
    ``end_idx`` as the last frame (what older reader code did). A span outside
    ``[0, total_frames]`` or empty is an error, not silently cut."""
    path, total = store.path, store.total
    if ANNOTATIONS not in store.keys:
        return []
    array = store.group[ANNOTATIONS]
    if array.ndim != 1:
        raise InputError(path, f"'{ANNOTATIONS}' has shape {array.shape}, expected (N,) JSON entries")
    segments = []
    for index, raw in enumerate(np.asarray(array[:]).tolist()):
        try:
            entry = json.loads(raw.decode("utf-8") if isinstance(raw, bytes) else str(raw))
            text, start, stop = str(entry["text"]), int(entry["start_idx"]), int(entry["end_idx"])
        except (ValueError, KeyError, TypeError, UnicodeDecodeError) as exc:
            raise InputError(
                path, f"'{ANNOTATIONS}'[{index}] is not a {{text, start_idx, end_idx}} JSON object ({exc})"
            ) from exc
        stop += 1 if end == "inclusive" else 0
        if not 0 <= start < stop <= total:
            raise InputError(
                path, f"'{ANNOTATIONS}'[{index}] spans frames [{start}, {stop}) outside [0, {total}) ({end} end_idx)"
            )
        segments.append(Segment(index, start, stop, text.strip()))
    return segments


def _segments(path: Path, cfg: dict[str, Any]) -> list[Segment]:
    """One segment per annotation, or the whole store when there is none."""
    store = open_store(path)
    segments = read_annotations(store, cfg.get("annotation_end", "exclusive"))
    return segments or [Segment(None, 0, store.total, "")]


def _episode_id(store: str, segment: Segment) -> str:
    return store if segment.index is None else f"{store}--seg{segment.index:03d}"


def _store_episodes(store: str, path: Path, cfg: dict[str, Any]) -> list[str]:
    """Episode ids of one store. A store that cannot be read is listed whole, so that its
    ingest job (not the listing of every other store) fails with the one-line reason."""
    try:
        return [_episode_id(store, s) for s in _segments(path, cfg)]
    except Exception:  # a broken store of any kind: its own ingest job reports it in one line
        return [store]


def list_episodes(cfg: dict[str, Any]) -> list[str]:
    return [e for store, path in _stores(cfg).items() for e in _store_episodes(store, path, cfg)]


def episode_files(cfg: dict[str, Any]) -> dict[str, list[Path]]:
    """Every file of the episode's store (a chunk edited in place leaves the folder's
    time alone); the segments of one store share them."""
    out = {}
    for store, path in _stores(cfg).items():
        files = sorted(p for p in path.rglob("*") if p.is_file())
        for episode in _store_episodes(store, path, cfg):
            out[episode] = files
    return out


def _locate(cfg: dict[str, Any], episode: str) -> tuple[Path, str, int | None]:
    """(store folder, store id, annotation index or None) of an episode id."""
    stores = _stores(cfg)
    if episode in stores:
        return stores[episode], episode, None
    match = SEGMENT_ID.fullmatch(episode)
    if match and match["store"] in stores:
        return stores[match["store"]], match["store"], int(match["index"])
    raise InputError(_root(cfg) / episode, "no such EgoVerse episode")


# --- reading -------------------------------------------------------------------------------


def _rows(store: Store, key: str, width: int | None) -> np.ndarray | None:
    """Rows ``[0, total_frames)`` of a (T,) or (T, width) numeric array, None when absent."""
    if key not in store.keys:
        return None
    array = store.group[key]
    check_shape(store.path, key, array.shape, (None,) if width is None else (None, width), array.dtype.itemsize)
    if array.shape[0] < store.total:
        raise InputError(store.path, f"'{key}' has {array.shape[0]} rows, total_frames is {store.total}")
    return np.asarray(array[: store.total])


def head_pose_matrices(path: Path, pose: np.ndarray) -> np.ndarray:
    """(T, 4, 4) camera-to-world from (T, 7) ``[x, y, z, qw, qx, qy, qz]`` (w first)."""
    pose = np.asarray(pose, dtype=np.float64)
    if not np.isfinite(pose).all():
        raise InputError(path, f"'{HEAD_POSE}' holds non-finite values")
    from scipy.spatial.transform import Rotation

    quat = pose[:, 3:]
    norms = np.linalg.norm(quat, axis=1)
    if not (norms > 1e-6).all():
        raise InputError(path, f"'{HEAD_POSE}' holds zero quaternions (frame {int(np.argmin(norms))})")
    out = np.tile(np.eye(4), (len(pose), 1, 1))
    out[:, :3, :3] = Rotation.from_quat((quat / norms[:, None])[:, [1, 2, 3, 0]]).as_matrix()  # scipy: xyzw
    out[:, :3, 3] = pose[:, :3]
    return out


def resolve_fps(declared: float | None, timestamps_ns: np.ndarray | None) -> tuple[float, float | None]:
    """(fps, rate of the timestamps or None). The timestamps are the measurement: when the
    declared ``fps`` is missing or differs from their median rate by more than 1 %, their
    rate wins. Non-increasing steps are ignored (dropped or repeated stamps)."""
    measured = None
    if timestamps_ns is not None and len(timestamps_ns) > 2:
        steps = np.diff(np.asarray(timestamps_ns, dtype=np.int64))
        steps = steps[steps > 0]
        if len(steps) >= 2:
            measured = 1e9 / float(np.median(steps))
    if declared and declared > 0 and (measured is None or abs(measured - declared) <= FPS_TOLERANCE * declared):
        return float(declared), measured
    if measured is None:
        raise ValueError(f"no usable fps: attribute 'fps' is {declared!r} and '{TIMESTAMPS}' gives no rate")
    return measured, measured


def keypoint_order(path: Path, cfg: dict[str, Any], attrs: dict[str, Any]) -> tuple[str, str]:
    """(order, why) of the keypoint arrays. ``keypoint_order: auto`` (the default) decides
    from the attributes: a ``schema_version`` or a ``human_*`` embodiment is the current
    spec (MANO order); ``aria_*`` without one is Aria's raw layout; ``MECKA_*`` is MediaPipe.
    Anything else must be named in the source's entry."""
    chosen = cfg.get("keypoint_order", "auto")
    if chosen != "auto":
        return chosen, "keypoint_order option"
    embodiment = attr_text(attrs.get("embodiment", "")).lower()
    if attrs.get("schema_version"):
        return "mano", f"schema_version {attr_text(attrs['schema_version'])}"
    for prefix, order in (("human_", "mano"), ("aria", "aria"), ("mecka", "mediapipe")):
        if embodiment.startswith(prefix):
            return order, f"embodiment {attrs['embodiment']}"
    raise InputError(
        path,
        f"cannot tell the keypoint order of embodiment {attrs.get('embodiment')!r} without a "
        "schema_version; set the source's keypoint_order to mano, aria or mediapipe",
    )


def to_openpose(points: np.ndarray, order: str) -> np.ndarray:
    """(T, 21, 3) keypoints in ``order`` → our OpenPose order. For Aria raw data slot 1
    (thumb CMC, which Aria does not track) is placed on the wrist → thumb MCP segment at
    :data:`THUMB_CMC_FRACTION`."""
    source = KEYPOINT_ORDERS[order]
    out = np.stack([points[:, k] if k is not None else np.full(points.shape[::2], np.nan) for k in source], axis=1)
    if order == "aria":
        out[:, 1] = out[:, 0] + THUMB_CMC_FRACTION * (out[:, 2] - out[:, 0])
    return out


def present_frames(points: np.ndarray, flags: np.ndarray | None = None) -> np.ndarray:
    """(T,) bool: frames whose 21 points are a measurement. Missing-hand markers: any NaN
    or infinite value, any coordinate of magnitude ≥ :data:`SENTINEL` (Aria's 1e9), any
    point exactly at the origin (zero rows: a tracked point is never exactly there), and
    ``flags`` (``obs_frame_valid``) false."""
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(points).all(axis=(1, 2)) & ~(np.abs(points) >= SENTINEL).any(axis=(1, 2))
    ok &= ~(points == 0).all(axis=2).any(axis=1)
    return ok if flags is None else ok & flags


def _frame_flags(store: Store, side: str) -> np.ndarray | None:
    """``obs_frame_valid`` and ``<side>.obs_frame_valid`` ((T,) or (T, 1), nonzero = valid)
    combined; None when neither is stored."""
    flags = None
    for key in ("obs_frame_valid", f"{side}.obs_frame_valid"):
        if key not in store.keys:
            continue
        values = _rows(store, key, 1 if store.group[key].ndim == 2 else None)
        values = np.asarray(values).reshape(store.total) != 0
        flags = values if flags is None else flags & values
    return flags


def _camera_entry(mapping: dict[str, Any]) -> tuple[str, Any] | None:
    """The front camera's entry: ``front_1``, else a key with ``front``, else the only one."""
    if CAMERA in mapping:
        return CAMERA, mapping[CAMERA]
    front = [k for k in mapping if "front" in str(k).lower()]
    if front:
        return front[0], mapping[front[0]]
    return next(iter(mapping.items())) if len(mapping) == 1 else None


def _as_mapping(value: Any) -> dict[str, Any] | None:
    """An attribute that should be a mapping; some writers store it as a JSON string."""
    if isinstance(value, (str, bytes)):
        try:
            value = json.loads(value)
        except ValueError:
            return None
    return value if isinstance(value, dict) and value else None


def _pinhole(path: Path, value: Any, where: str) -> np.ndarray:
    """3×3 K from a 3×4 ``[K|0]`` (or a bare 3×3)."""
    try:
        matrix = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(path, f"{where} is not a numeric matrix") from exc
    if matrix.shape not in ((3, 4), (3, 3)):
        raise InputError(path, f"{where} has shape {matrix.shape}, expected a 3x4 [K|0]")
    return matrix[:, :3]


def _rescaled(path: Path, K: np.ndarray, at: tuple[int, int], size: tuple[int, int], what: str) -> np.ndarray:
    """K given for an image of size ``at`` for the frames' ``size``; a different aspect
    ratio (a crop, not a resize) is an error."""
    if at == size:
        return K
    sx, sy = size[0] / at[0], size[1] / at[1]
    if abs(sx - sy) > 0.01 * max(sx, sy):
        raise InputError(
            path, f"the frames are {size[0]}x{size[1]} but {what} is for {at[0]}x{at[1]} (another aspect ratio)"
        )
    return scale_intrinsics(K, sx, sy)


def resolve_intrinsics(path: Path, attrs: dict[str, Any], size: tuple[int, int]) -> tuple[np.ndarray, str]:
    """(K at the frames' ``size``, where it came from), in this order:

    1. ``attrs["intrinsics"][camera]``: 3×4 ``[K|0]`` at the stored frames' size;
    2. ``attrs["calibration"]["cameras"][camera]["K"]`` (v3.1), rescaled from its
       ``resolution`` when that is given; frames it declares unrectified are refused;
    3. the official per-embodiment constants (:data:`CONSTANT_INTRINSICS`), rescaled.

    ``camera`` is ``front_1``, else an entry named ``front…``, else a single entry."""
    intrinsics = _as_mapping(attrs.get("intrinsics"))
    entry = _camera_entry(intrinsics) if intrinsics else None
    if entry:
        return _pinhole(path, entry[1], f"attribute intrinsics[{entry[0]!r}]"), f"attrs.intrinsics.{entry[0]}"
    calibration = _as_mapping(attrs.get("calibration"))
    cameras = _as_mapping(calibration.get("cameras")) if calibration else None
    entry = _camera_entry(cameras) if cameras else None
    if entry and isinstance(entry[1], dict) and entry[1].get("K") is not None:
        name, camera = entry
        if camera.get("rectified", True) is False:
            raise InputError(
                path,
                f"calibration camera {name!r} declares unrectified frames (model {camera.get('model')}); a pinhole K cannot describe them",
            )
        K = _pinhole(path, camera["K"], f"calibration.cameras[{name!r}].K")
        resolution = camera.get("resolution")
        if resolution is not None:
            K = _rescaled(path, K, (int(resolution[0]), int(resolution[1])), size, f"calibration.cameras[{name!r}]")
        return K, f"attrs.calibration.cameras.{name}"
    embodiment = attr_text(attrs.get("embodiment", "")).lower()
    for name, ((fx, fy, cx, cy), at) in CONSTANT_INTRINSICS.items():
        if embodiment.startswith(name):
            K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
            return _rescaled(path, K, at, size, f"the {name} constant intrinsics"), f"constants.{name}"
    raise InputError(
        path,
        f"no intrinsics: no attribute 'intrinsics' or 'calibration', and no constants for embodiment {attrs.get('embodiment')!r}",
    )


def decode_jpeg(path: Path, data: Any, index: int) -> np.ndarray:
    """One ``images.front_1`` entry → (H, W, 3) uint8 RGB."""
    import cv2

    raw = data
    while isinstance(raw, np.ndarray) and raw.shape == ():  # zarr may wrap one entry in 0-d arrays
        raw = raw.item()
    frame = None
    if isinstance(raw, (bytes, bytearray)) and raw:
        frame = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_COLOR)
    if frame is None:
        raise InputError(path, f"'{IMAGES}'[{index}] is not a decodable JPEG")
    return cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)  # OpenCV decodes to BGR


def _frames(path: Path, images: Any, start: int, end: int, size: tuple[int, int]) -> Iterator[np.ndarray]:
    """Decoded frames ``[start, end)``, read :data:`FRAMES_PER_READ` at a time, each of
    ``size`` = (width, height)."""
    for chunk in range(start, end, FRAMES_PER_READ):
        for offset, data in enumerate(np.asarray(images[chunk : min(chunk + FRAMES_PER_READ, end)])):
            frame = decode_jpeg(path, data, chunk + offset)
            if frame.shape[1::-1] != size:
                raise InputError(
                    path,
                    f"'{IMAGES}'[{chunk + offset}] is {frame.shape[1]}x{frame.shape[0]}, frame {start} is {size[0]}x{size[1]}",
                )
            yield frame


def _images(store: Store) -> Any:
    if IMAGES not in store.keys:
        raise InputError(store.path, f"missing key '{IMAGES}'")
    images = store.group[IMAGES]
    if images.ndim != 1:
        raise InputError(store.path, f"'{IMAGES}' has shape {images.shape}, expected (T,) JPEG bytes")
    if images.shape[0] < store.total:
        raise InputError(store.path, f"'{IMAGES}' has {images.shape[0]} frames, total_frames is {store.total}")
    return images


def _keypoints(store: Store, order: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per side stored: (keypoints (T, 21, 3) in OpenPose order, present (T,))."""
    out = {}
    for side in SIDES:
        values = _rows(store, f"{side}.obs_keypoints", 63)
        if values is None:
            continue
        raw = np.asarray(values, dtype=np.float64).reshape(store.total, 21, 3)
        out[side] = (to_openpose(raw, order), present_frames(raw, _frame_flags(store, side)))
    if not out:
        raise InputError(store.path, "missing key 'left.obs_keypoints' and 'right.obs_keypoints'")
    return out


def _to_camera(T_world_cam: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(T, 21, 3) world points → camera frame, per frame."""
    T_cam_world = invert_transform(T_world_cam)
    return np.einsum("tij,tkj->tki", T_cam_world[:, :3, :3], points) + T_cam_world[:, None, :3, 3]


def _instruction(segment: Segment, attrs: dict[str, Any]) -> str:
    """The segment's annotation text; else ``task_description``; else ``task_name`` read
    as words (``fold_clothes`` → ``fold clothes``)."""
    if segment.text:
        return segment.text
    if attrs.get("task_description"):
        return attr_text(attrs["task_description"]).strip()
    return attr_text(attrs.get("task_name", "")).replace("_", " ").strip()


def ingest(cfg: dict[str, Any], source: str, episode: str, out_dir: str | Path) -> None:
    path, store, index = _locate(cfg, episode)
    segments = {s.index: s for s in _segments(path, cfg)}
    if index not in segments:
        raise InputError(
            path,
            f"no episode {episode!r} in this store (its episodes: {[_episode_id(store, s) for s in segments.values()]})",
        )
    segment = segments[index]
    store = open_store(path)
    attrs = store.attrs
    images = _images(store)
    head = _rows(store, HEAD_POSE, 7)
    if head is None:
        raise InputError(path, f"missing key '{HEAD_POSE}'")
    order, order_why = keypoint_order(path, cfg, attrs)
    hands = _keypoints(store, order)
    try:
        fps, measured = resolve_fps(attrs.get("fps"), _rows(store, TIMESTAMPS, None))
    except ValueError as exc:
        raise InputError(path, str(exc)) from exc

    frames = slice(segment.start, segment.end)
    T_world_cam = head_pose_matrices(path, head[frames])
    first = decode_jpeg(path, images[segment.start], segment.start)
    size = (first.shape[1], first.shape[0])
    K, intrinsics_from = resolve_intrinsics(path, attrs, size)
    K = validate_intrinsics(path, K, *size)
    keypoints_cam, present = {}, {}
    for side, (points, ok) in hands.items():
        ok = ok[frames]
        if not ok.any():
            continue
        points = np.where(ok[:, None, None], points[frames], np.nan)
        keypoints_cam[side] = (
            _to_camera(T_world_cam, points) if cfg.get("keypoints_frame", "world") == "world" else points
        )
        present[side] = ok
    if not present:
        raise InputError(path, f"no hand keypoints in any frame of [{segment.start}, {segment.end})")
    z = np.concatenate([kp[ok][..., 2].ravel() for kp, ok in zip(keypoints_cam.values(), present.values())])
    if not np.median(z) > 0:
        raise InputError(
            path,
            f"the hand keypoints lie behind the camera under '{HEAD_POSE}' (read as camera-to-world "
            "[x y z qw qx qy qz], OpenCV axes); check the quaternion order and keypoints_frame",
        )
    meta = EpisodeMeta(
        source=source,
        episode=episode,
        fps=fps,
        width=size[0],
        height=size[1],
        num_frames=segment.end - segment.start,
        instruction=_instruction(segment, attrs),
        hands=sorted(present),
        K=K.tolist(),
        camera_motion="source",
        provenance={
            "adapter": "egoverse",
            "source_file": workflow_path(path),
            "frame_range": [segment.start, segment.end],
            "annotation_index": segment.index,
            "embodiment": attr_text(attrs.get("embodiment", "")),
            "schema_version": attr_text(attrs["schema_version"]) if attrs.get("schema_version") else None,
            "keypoint_order": order,
            "keypoint_order_from": order_why,
            "intrinsics_from": intrinsics_from,
            "declared_fps": attrs.get("fps"),
            "timestamps_fps": measured,
            "camera_convention": "opencv",
        },
    )
    video = _frames(path, images, segment.start, segment.end, size)
    write_episode_folder(out_dir, meta, video, T_world_cam, keypoints_cam, present, max_side_px=cfg.get("max_side_px"))
