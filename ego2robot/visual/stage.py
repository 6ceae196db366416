"""The three visual stages of one episode: ``masks``, ``inpaint``, ``depth`` (App. A.4).

Each function reads the episode (and its upstream visual files), runs the built-in or the
plug-in named in ``params.yaml``, and writes one file of :mod:`ego2robot.io.visual`.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from ego2robot import plugins
from ego2robot.errors import ConfigError, InputError
from ego2robot.io import episode as episode_io
from ego2robot.io import tables, video
from ego2robot.io import visual as visual_io
from ego2robot.progress import progress
from ego2robot.visual import depth as depth_lib
from ego2robot.visual.mask_postprocess import chunk_ranges, merge_chunks, postprocess

log = logging.getLogger(__name__)

SENSOR_DEPTH_FILE = "depth.npz"  # in the episode folder when episode.json has_sensor_depth


def _episode(episode_dir: Path) -> tuple[episode_io.EpisodeMeta, np.ndarray]:
    meta = episode_io.read_meta(episode_dir)
    frames = video.read_frames(episode_dir / "rgb.mp4")
    if frames.shape[1:3] != (meta.height, meta.width):
        raise InputError(episode_dir / "rgb.mp4", f"frames are {frames.shape[2]}x{frames.shape[1]}, episode.json says {meta.width}x{meta.height}")
    return meta, frames


def anchor_index(length: int, anchor: str) -> int:
    """The prompt frame of a chunk (A.4: the middle frame)."""
    return {"first": 0, "middle": length // 2, "last": length - 1}[anchor]


def segment_episode(frames: np.ndarray, hands: dict[str, dict[str, np.ndarray]], K: np.ndarray,
                    params: dict[str, Any]) -> np.ndarray:  # fmt: skip
    """Person masks of every frame: chunked segmentation, OR-merged, then A.4 post-processing."""
    name = params["segmenter"]
    if name == "builtin":
        from ego2robot.visual.arm_segmentation import segment_arms

        settings = (params.get("settings") or {}).get("builtin") or {}

        def segment(start: int, end: int) -> np.ndarray:
            return segment_arms(frames[start:end], {h: a["keypoints"][start:end] for h, a in hands.items()},
                                {h: a["valid"][start:end] for h, a in hands.items()}, K, settings)  # fmt: skip
    else:
        model = plugins.make("ego2robot.segmenters", name, params.get("settings"), "masks.segmenter")

        def segment(start: int, end: int) -> np.ndarray:
            return np.asarray(model(frames[start:end], params["text_prompt"], anchor_index(end - start, params["anchor"])), bool)

    chunks = []
    ranges = chunk_ranges(len(frames), params["chunk_frames"], params["chunk_overlap_frames"])
    for start, end in progress(ranges, total=len(ranges), desc="masks", unit="chunk"):
        masks = segment(start, end)
        if masks.shape != (end - start, *frames.shape[1:3]):
            raise ConfigError("masks.segmenter", f"{name!r} returned masks of shape {masks.shape} for {end - start} frames of {frames.shape[1:3]}")
        chunks.append((start, masks))
    return postprocess(merge_chunks(len(frames), chunks), params["postprocess"])


def run_masks(episode_dir: str | Path, out_file: str | Path, params: dict[str, Any]) -> np.ndarray:
    episode_dir = Path(episode_dir)
    start = time.perf_counter()
    meta, frames = _episode(episode_dir)
    table = tables.read_table(episode_dir / "hands.parquet", tables.HANDS_SCHEMA)
    hands = {h: tables.hand_arrays(table, h, meta.num_frames) for h in meta.hands}
    masks = segment_episode(frames, hands, meta.intrinsics, params)
    visual_io.write_masks(out_file, masks)
    log.info("masks: %d frames, mean area %.2f %%, %.2f s/frame", len(masks), 100 * masks.mean(),
             (time.perf_counter() - start) / max(len(masks), 1))  # fmt: skip
    return masks


def inpaint_frames(frames: np.ndarray, masks: np.ndarray, params: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """(filled frames, fill regions) by the inpainter ``params['method']`` names."""
    from ego2robot.visual.inpaint import fill_regions, inpaint_video

    name = params["method"]
    if name == "builtin":
        result = inpaint_video(frames, masks, (params.get("settings") or {}).get("builtin"))
        return result.frames, result.regions
    settings = (params.get("settings") or {}).get(name) or {}
    model = plugins.make("ego2robot.inpainters", name, params.get("settings"), "inpaint.method")
    regions = fill_regions(masks, int(settings.get("mask_dilation", 4)))
    filled = np.asarray(model(frames, regions))
    if filled.shape != frames.shape:
        raise ConfigError("inpaint.method", f"{name!r} returned {filled.shape} for frames {frames.shape}")
    out = frames.copy()
    out[regions] = filled[regions]  # outside the region the source stays bit-identical
    return out, regions


def run_inpaint(episode_dir: str | Path, masks_file: str | Path, out_file: str | Path, params: dict[str, Any]) -> None:
    start = time.perf_counter()
    _, frames = _episode(Path(episode_dir))
    masks = visual_io.read_masks(masks_file)
    if masks.shape != frames.shape[:3]:
        raise InputError(masks_file, f"masks {masks.shape} do not match the video {frames.shape[:3]}")
    filled, regions = inpaint_frames(frames, masks, params)
    visual_io.write_inpainted(out_file, filled, regions)
    log.info("inpaint: %.2f s/frame", (time.perf_counter() - start) / max(len(frames), 1))


def support_plane(gripper_file: str | Path, world_up: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The built-in support plane from the TCP positions at grasp and release events (all
    valid TCP positions when there are fewer than two events); None without any."""
    table = tables.read_table(gripper_file, tables.GRIPPER_SCHEMA)
    points, fallback = [], []
    for hand in sorted(set(table.column("hand").to_pylist())):
        arrays = tables.gripper_arrays(table, hand)
        ok = arrays["valid"] & np.isfinite(arrays["position"]).all(axis=1)
        width = np.where(ok, arrays["width"], np.nan)
        points.append(arrays["position"][depth_lib.grasp_events(width)])
        fallback.append(arrays["position"][ok])
    events = np.concatenate(points) if points else np.empty((0, 3))
    events = events[np.isfinite(events).all(axis=1)]
    if len(events) < 2:
        events = np.concatenate(fallback) if fallback else np.empty((0, 3))
    if len(events) < 2:
        return None
    return depth_lib.fit_support_plane(events, world_up)


def run_depth(episode_dir: str | Path, gripper_file: str | Path, masks_file: str | Path, out_file: str | Path,
              params: dict[str, Any]) -> visual_io.SceneDepth:  # fmt: skip
    """Sensor depth when the episode has it (and ``use_sensor_depth``), else the estimator."""
    episode_dir = Path(episode_dir)
    meta = episode_io.read_meta(episode_dir)
    if meta.has_sensor_depth and params["use_sensor_depth"]:
        sensor = episode_io.read_npz(episode_dir / SENSOR_DEPTH_FILE)
        if "depth" not in sensor or sensor["depth"].shape != (meta.num_frames, meta.height, meta.width):
            raise InputError(episode_dir / SENSOR_DEPTH_FILE, f"expected depth ({meta.num_frames}, {meta.height}, {meta.width}) in metres")
        result = visual_io.SceneDepth("sensor", depth=np.where(sensor["depth"] > 0, sensor["depth"], np.inf))
        visual_io.write_depth(out_file, result)
        return result
    up = np.asarray(meta.provenance.get("world_up", [0.0, 0.0, 1.0]), float)
    plane = support_plane(gripper_file, up)
    name = params["estimator"]
    if name == "builtin":
        result = visual_io.SceneDepth("none") if plane is None else visual_io.SceneDepth("plane", normal=plane[0], offset=plane[1])
        if plane is None:
            log.warning("depth: no valid gripper pose to fit a support plane; nothing will occlude the gripper")
        visual_io.write_depth(out_file, result)
        return result
    model = _depth_model(name, params)
    T_world_cam = tables.camera_poses(tables.read_table(episode_dir / "camera.parquet", tables.CAMERA_SCHEMA))
    masks = visual_io.read_masks(masks_file)
    out = np.empty((meta.num_frames, meta.height, meta.width), np.float32)
    for t, frame in enumerate(video.iter_frames(episode_dir / "rgb.mp4")):
        estimate = np.asarray(model(frame), np.float32)
        if getattr(model, "relative", True):
            if plane is None:
                raise InputError(gripper_file, "a relative depth model needs a support plane to scale it, and no gripper pose is valid")
            reference = depth_lib.plane_depth(plane[0], plane[1], meta.intrinsics, T_world_cam[t], meta.width, meta.height)
            estimate = depth_lib.scale_to_plane(estimate, reference, masks[t])
        out[t] = estimate
    result = visual_io.SceneDepth("model", depth=out)
    visual_io.write_depth(out_file, result)
    return result


def _depth_model(name: str, params: dict[str, Any]) -> depth_lib.DepthModel:
    settings = (params.get("settings") or {}).get(name) or {}
    if name == "torchscript":
        if "path" not in settings:
            raise ConfigError("depth.settings.torchscript.path", "the TorchScript depth model needs a local file path")
        return depth_lib.TorchScriptDepth(settings["path"])
    return plugins.make("ego2robot.depth_models", name, params.get("settings"), "depth.estimator")
