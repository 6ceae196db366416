"""The ``depth`` stage of one episode (App. A.4 scene depth): the episode's sensor depth when
it has one, else the built-in support plane fitted to the grasp and release positions, or a
depth plug-in's per-frame map scaled to that plane; written by :mod:`ego2robot.io.visual`."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from ego2robot import plugins
from ego2robot.errors import ConfigError, InputError
from ego2robot.geometry.plane import plane_depth
from ego2robot.io import episode as episode_io
from ego2robot.io import tables, video
from ego2robot.io import visual as visual_io
from ego2robot.visual import depth as depth_lib

log = logging.getLogger(__name__)

SENSOR_DEPTH_FILE = "depth.npz"  # in the episode folder when episode.json has_sensor_depth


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


def run_depth(
    episode_dir: str | Path,
    gripper_file: str | Path,
    masks_file: str | Path,
    out_file: str | Path,
    params: depth_lib.DepthSettings | dict[str, Any],
) -> visual_io.SceneDepth:
    """Sensor depth when the episode has it (and ``use_sensor_depth``), else the estimator."""
    params = params if isinstance(params, depth_lib.DepthSettings) else depth_lib.DepthSettings.from_params(params)
    episode_dir = Path(episode_dir)
    meta = episode_io.read_meta(episode_dir)
    if meta.has_sensor_depth and params.use_sensor_depth:
        sensor = episode_io.read_npz(episode_dir / SENSOR_DEPTH_FILE)
        if "depth" not in sensor or sensor["depth"].shape != (meta.num_frames, meta.height, meta.width):
            raise InputError(
                episode_dir / SENSOR_DEPTH_FILE,
                f"expected depth ({meta.num_frames}, {meta.height}, {meta.width}) in metres",
            )
        result = visual_io.SceneDepth("sensor", depth=np.where(sensor["depth"] > 0, sensor["depth"], np.inf))
        visual_io.write_depth(out_file, result)
        return result
    up = np.asarray(meta.provenance.get("world_up", [0.0, 0.0, 1.0]), float)
    plane = support_plane(gripper_file, up)
    name = params.estimator
    if name == "builtin":
        result = (
            visual_io.SceneDepth("none")
            if plane is None
            else visual_io.SceneDepth("plane", normal=plane[0], offset=plane[1])
        )
        if plane is None:
            log.warning("depth: no valid gripper pose to fit a support plane; nothing will occlude the gripper")
        visual_io.write_depth(out_file, result)
        return result
    model = _depth_model(name, params)
    T_world_cam = tables.camera_poses(tables.read_table(episode_dir / "camera.parquet", tables.CAMERA_SCHEMA))
    masks = visual_io.episode_masks(masks_file, meta)
    # float16 as stored: a long episode's depth is the largest array this stage holds
    out = np.empty((meta.num_frames, meta.height, meta.width), np.float16)
    for t, frame in enumerate(video.iter_frames(episode_dir / "rgb.mp4")):
        estimate = np.asarray(model(frame), np.float32)
        if getattr(model, "relative", True):
            if plane is None:
                raise InputError(
                    gripper_file,
                    "a relative depth model needs a support plane to scale it, and no gripper pose is valid",
                )
            reference = plane_depth(plane[0], plane[1], meta.intrinsics, T_world_cam[t], meta.width, meta.height)
            if getattr(model, "disparity", False):
                estimate = depth_lib.align_disparity_to_plane(estimate, reference, masks[t])
            else:
                estimate = depth_lib.scale_to_plane(estimate, reference, masks[t])
        out[t] = estimate
    result = visual_io.SceneDepth("model", depth=out)
    visual_io.write_depth(out_file, result)
    return result


def _depth_model(name: str, params: depth_lib.DepthSettings) -> depth_lib.DepthModel:
    settings = params.settings.get(name) or {}
    if name == "torchscript":
        if "path" not in settings:
            raise ConfigError("depth.settings.torchscript.path", "the TorchScript depth model needs a local file path")
        return depth_lib.TorchScriptDepth(settings["path"])
    return plugins.make("ego2robot.depth_models", name, params.settings, "depth.estimator")
