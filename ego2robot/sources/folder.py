"""Folder adapter: a directory of episode folders already in the episode contract.

``path/<episode>/{episode.json, rgb.mp4, camera.parquet, hands.parquet}`` — for users'
own data converted once. Ingest validates every file against the contract (fields,
schemas, frame counts) and copies the folder; nothing is re-encoded.
"""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ego2robot.errors import InputError
from ego2robot.io import episode as episode_io
from ego2robot.io import tables
from ego2robot.io.atomic import atomic_dir
from ego2robot.sources.common import safe_id, source_root, video_frame_count
from ego2robot.storage import workflow_path  # the path as the workflow names it (docs/storage.md)

LAYOUTS = ("<path>/<episode>/episode.json (+ rgb.mp4, camera.parquet, hands.parquet)",)


def _root(cfg: dict[str, Any]) -> Path:
    return source_root(cfg, "folder")


def _folders(cfg: dict[str, Any]) -> dict[str, Path]:
    root = _root(cfg)
    return {safe_id(p.name): p for p in sorted(root.iterdir()) if (p / "episode.json").is_file()}


def list_episodes(cfg: dict[str, Any]) -> list[str]:
    return list(_folders(cfg))


def episode_files(cfg: dict[str, Any]) -> dict[str, list[Path]]:
    return {
        episode: [folder / name for name in episode_io.EPISODE_FILES if (folder / name).is_file()]
        for episode, folder in _folders(cfg).items()
    }


def ingest(cfg: dict[str, Any], source: str, episode: str, out_dir: str | Path) -> None:
    folders = _folders(cfg)
    if episode not in folders:
        raise InputError(_root(cfg) / episode, "episode folder not found")
    src = folders[episode]
    meta = episode_io.read_meta(src)
    width, height, _fps, frames = video_frame_count(src / "rgb.mp4")
    if (width, height) != (meta.width, meta.height):
        raise InputError(src / "rgb.mp4", f"is {width}x{height}, episode.json says {meta.width}x{meta.height}")
    if frames != meta.num_frames:
        raise InputError(src / "rgb.mp4", f"has {frames} frames, episode.json says {meta.num_frames}")
    camera = tables.camera_poses(tables.read_table(src / "camera.parquet", tables.CAMERA_SCHEMA))
    if len(camera) != meta.num_frames or not np.isfinite(camera).all():
        raise InputError(src / "camera.parquet", f"needs {meta.num_frames} finite poses, has {len(camera)}")
    hands = tables.read_table(src / "hands.parquet", tables.HANDS_SCHEMA)
    for side in meta.hands:
        if not tables.hand_arrays(hands, side, meta.num_frames)["valid"].any():
            raise InputError(src / "hands.parquet", f"no valid row for the {side} hand listed in episode.json")
    with atomic_dir(out_dir) as tmp:
        for name in episode_io.EPISODE_FILES[1:]:
            shutil.copyfile(src / name, tmp / name)
        meta = replace(
            meta,
            source=source,
            episode=episode,
            provenance={**meta.provenance, "adapter": "folder", "source_file": workflow_path(src)},
        )
        episode_io.write_meta(tmp, meta)
