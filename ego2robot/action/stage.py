"""The action stage for one episode: episode folder → ``gripper.parquet``."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from ego2robot.action.trajectory import ActionSettings, HandTrajectory, align_hand
from ego2robot.errors import InputError
from ego2robot.io import episode as episode_io
from ego2robot.io import tables

log = logging.getLogger(__name__)


def align_episode(episode_dir: str | Path, params: dict[str, Any]) -> list[HandTrajectory]:
    """Gripper trajectories of every hand present in an episode folder (``params``: the
    ``action`` section)."""
    settings = ActionSettings.from_params(params)
    episode_dir = Path(episode_dir)
    meta = episode_io.read_meta(episode_dir)
    camera = tables.camera_poses(tables.read_table(episode_dir / "camera.parquet", tables.CAMERA_SCHEMA))
    if len(camera) != meta.num_frames:
        raise InputError(
            episode_dir / "camera.parquet", f"has {len(camera)} frames, episode.json says {meta.num_frames}"
        )
    hands = tables.read_table(episode_dir / "hands.parquet", tables.HANDS_SCHEMA)
    out = []
    for side in meta.hands:
        arrays = tables.hand_arrays(hands, side, meta.num_frames)
        trajectory = align_hand(arrays["keypoints"], arrays["valid"], camera, side, meta.fps, settings)
        log.info(
            "%s hand: %d/%d frames detected, %d small-gap, %d large-gap, %d velocity-filtered, %d frozen",
            side,
            trajectory.detected.sum(),
            meta.num_frames,
            (trajectory.gap == "small").sum(),
            (trajectory.gap == "large").sum(),
            trajectory.filtered.sum(),
            trajectory.frozen.sum(),
        )
        out.append(trajectory)
    return out


def run(episode_dir: str | Path, out_file: str | Path, params: dict[str, Any]) -> None:
    """Write ``gripper.parquet`` for one episode (atomically)."""
    tables.write_table(out_file, tables.gripper_table(align_episode(episode_dir, params)))
