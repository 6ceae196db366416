"""Reading what the render stage wrote for one (episode, morphology), with the episode's camera.

The render stage (:mod:`ego2robot.render.stage`) writes ``joints.npz`` beside the composite:
``tcp_world`` (T, 2, 4, 4), the TCP pose each arm reached, and ``gripper_width`` (T, 2), left
then right, NaN where no arm follows that hand. Curation and export both read it here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ego2robot.errors import InputError
from ego2robot.io import episode as episode_io
from ego2robot.io import tables


@dataclass
class RenderedEpisode:
    """What the render stage reached for one episode, with its camera."""

    meta: episode_io.EpisodeMeta
    tcp_world: np.ndarray  # (T, 2, 4, 4)
    gripper_width: np.ndarray  # (T, 2)
    T_world_cam: np.ndarray  # (T, 4, 4)


def read_rendered(episode_dir: str | Path, robot_dir: str | Path) -> RenderedEpisode:
    """The episode's meta and camera and the render stage's reached TCP poses, checked."""
    episode_dir, robot_dir = Path(episode_dir), Path(robot_dir)
    meta = episode_io.read_meta(episode_dir)
    T_world_cam = tables.camera_poses(tables.read_table(episode_dir / "camera.parquet", tables.CAMERA_SCHEMA))
    joints = episode_io.read_npz(robot_dir / "joints.npz")
    for key in ("tcp_world", "gripper_width"):
        if key not in joints:
            raise InputError(
                robot_dir / "joints.npz", f"has no {key!r} (written by an older render stage; rerun render)"
            )
    n = meta.num_frames
    if joints["tcp_world"].shape != (n, 2, 4, 4) or T_world_cam.shape != (n, 4, 4):
        raise InputError(
            robot_dir / "joints.npz", f"tcp_world is {joints['tcp_world'].shape}, the episode has {n} frames"
        )
    return RenderedEpisode(meta, joints["tcp_world"], joints["gripper_width"], T_world_cam)
