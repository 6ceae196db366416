"""Export one dataset (source × morphology) as a LeRobot v3.0 dataset.

Only curated frames of kept episodes go out (``data/curate/.../frames.parquet``), after the
source's speed alignment (:mod:`ego2robot.export.speed`). Each stretch of curated frames
becomes one LeRobot episode (runs separated by at most ``export.max_join_gap_s`` of removed
frames are one stretch), whose metadata names the source episode and frame range it came
from and its L3 audit status. A stretch shorter than ``export.min_episode_s`` at the exported
rate is dropped, and counted in info.json (``ego2robot.short_episodes_dropped``).

Features per frame:

- ``observation.images.ego``: the composited ego video (robot drawn in, human removed)
- ``observation.state`` (14): per arm, left then right, the TCP in the camera frame
  [x, y, z, rx, ry, rz (rotation vector), gripper opening (m)]
- ``action`` (14): per arm the App. C camera-frame relative action
  [Δx, Δy, Δz, Δrx, Δry, Δrz, gripper opening at the next step]
- ``valid`` (2): whether each arm is driven in that frame (a one-hand episode leaves the
  other arm's 7 values at zero); the loss mask of docs/training.md
- ``camera.intrinsics`` (4): fx, fy, cx, cy (pixels)
- ``camera.extrinsics`` (16): T_world_cam, row-major
- ``embodiment``: the structured prompt's field, ``h2r_<robot>`` (App. C)

and the instruction as the LeRobot task. Only ``observation.*`` keys (and the video) become
policy inputs in LeRobot; the camera and ``valid`` are outside that prefix on purpose
(docs/export.md, "Keys and what LeRobot makes of them").
"""

from __future__ import annotations

import functools
import json
import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ego2robot.action.state_action import state_action
from ego2robot.errors import InputError
from ego2robot.export import speed
from ego2robot.export.lerobot.layout import ExportEpisode, FeatureSpec, VideoSettings
from ego2robot.export.lerobot.writer import write_dataset
from ego2robot.geometry.camera import scale_intrinsics
from ego2robot.io import video
from ego2robot.io.curated import read_audit, read_curated
from ego2robot.io.rendered import RenderedEpisode, read_rendered
from ego2robot.settings import section

log = logging.getLogger(__name__)

VIDEO_KEY = "observation.images.ego"
ARM_NAMES = [f"{arm}_{v}" for arm in ("left", "right") for v in ("x", "y", "z", "rx", "ry", "rz", "gripper")]
FEATURES = {
    "observation.state": FeatureSpec("float32", (14,), ARM_NAMES),
    "action": FeatureSpec("float32", (14,), ARM_NAMES),
    "valid": FeatureSpec("bool", (2,), ["left", "right"]),
    "camera.intrinsics": FeatureSpec("float32", (4,), ["fx", "fy", "cx", "cy"]),
    "camera.extrinsics": FeatureSpec("float32", (16,), [f"T_world_cam_{r}{c}" for r in range(4) for c in range(4)]),
    "embodiment": FeatureSpec("string", (1,), None),
}


@section("export")
@dataclass
class ExportSettings:
    """The ``export`` section of ``params.yaml`` (no defaults: :mod:`ego2robot.settings`).

    The two file-size targets are ``int | float``: info.json records them as the file gives
    them (``100``, not ``100.0``), and the schema allows a fraction of a MB."""

    chunks_size: int  # files per chunk folder
    data_files_size_in_mb: int | float  # Parquet file size target
    video_files_size_in_mb: int | float  # video file size target
    speed_mode: str  # speed.MODES
    video_codec: str  # layout.ENCODERS
    pix_fmt: str
    crf: int
    video_max_side_px: int | None  # None: the composite's size
    embodiment_prefix: str  # App. C: embodiment {prefix}_{morphology}
    prompt_template: str  # App. C structured prompt, recorded in info.json
    min_episode_s: float  # exported episodes shorter than this (at the exported rate) are dropped
    max_join_gap_s: float  # curated runs this close (source time) are one exported episode

    def video(self) -> VideoSettings:
        """The writer's video encoding (its gop and preset are LeRobot's, not knobs)."""
        return VideoSettings(codec=self.video_codec, pix_fmt=self.pix_fmt, crf=self.crf)


def export_settings(params: Mapping[str, Any] | ExportSettings) -> ExportSettings:
    """``params`` (the ``export`` section) typed; a typed one as it is."""
    return params if isinstance(params, ExportSettings) else ExportSettings.from_params(params)


def embodiment(prefix: str, morphology: str) -> str:
    """The structured prompt's embodiment field: ``{type}_{model}``, e.g. ``h2r_panda``."""
    return f"{prefix}_{morphology}"


def episode_pieces(
    rendered: RenderedEpisode,
    robot_dir: Path,
    curated: np.ndarray,
    factor: float,
    mode: str,
    emb: str,
    audit: dict[str, Any],
    size: tuple[int, int] | None = None,
    max_join_gap: int = 0,
    min_frames: int = 1,
) -> tuple[list[ExportEpisode], list[int]]:
    """(the exported episodes of one source episode, one per curated stretch; the frame
    counts of the stretches dropped as shorter than ``min_frames``). Runs of curated frames
    at most ``max_join_gap`` source frames apart are one stretch; frames are resized to
    ``size`` = (width, height) (default: the composite's) and K with them."""
    meta, T_world_cam = rendered.meta, rendered.T_world_cam
    size = size or (meta.width, meta.height)
    K = scale_intrinsics(np.asarray(meta.K, float), size[0] / meta.width, size[1] / meta.height)
    intrinsics = np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]], np.float32)
    out, dropped = [], []
    for picks in speed.split_at_gaps(speed.select_frames(curated, factor, mode), curated, max_join_gap):
        if len(picks) < min_frames:
            dropped.append(len(picks))
            continue
        motion = state_action(rendered.tcp_world[picks], rendered.gripper_width[picks], T_world_cam[picks])
        n = len(picks)
        data = {
            "observation.state": motion.state.astype(np.float32),
            "action": motion.action.astype(np.float32),
            "valid": motion.arm_valid,
            "camera.intrinsics": np.repeat(intrinsics[None], n, axis=0),
            "camera.extrinsics": T_world_cam[picks].reshape(n, 16).astype(np.float32),
            "embodiment": np.array([emb] * n),
        }
        meta_row = {
            "source": meta.source,
            "source_episode": meta.episode,
            "source_start_frame": int(picks[0]),
            "source_end_frame": int(picks[-1]) + 1,
            "l3_status": str(audit.get("status", "unaudited")),
        }
        frames = functools.partial(_frames_at, robot_dir / "composite.mp4", picks, size)
        out.append(ExportEpisode(frames, data, meta.instruction, meta_row))
    return out, dropped


def _frames_at(path: Path, picks: np.ndarray, size: tuple[int, int]):
    return video.resized(video.iter_frames_at(path, picks), size)


def run_export(
    items: list[tuple[str, str, str | None]],
    curate_dir: str | Path,
    out_dir: str | Path,
    source: str,
    morphology: str,
    source_cfg: dict[str, Any],
    params: ExportSettings | Mapping[str, Any],
) -> dict[str, Any]:
    """Rule ``export_dataset``: ``items`` are (episode dir, render dir, audit file) per episode;
    ``params`` is the ``export`` section (typed here, once per job)."""
    params = export_settings(params)
    curated = read_curated(curate_dir)
    factor, mode = float(source_cfg["speed_factor"]), params.speed_mode
    emb = embodiment(params.embodiment_prefix, morphology)
    pieces: list[ExportEpisode] = []
    fps = size = None
    curated_frames, audits, dropped = 0, {}, []
    min_frames = max_join_gap = None  # set from the first episode's rate
    for episode_dir, robot_dir, audit_file in items:
        episode_dir, robot_dir = Path(episode_dir), Path(robot_dir)
        rendered = read_rendered(episode_dir, robot_dir)
        meta = rendered.meta
        mask = curated.get(meta.episode)
        if mask is None:
            raise InputError(Path(curate_dir) / "frames.parquet", f"has no rows for episode {meta.episode!r}")
        audit = read_audit(audit_file)
        audits[meta.episode] = audit.get("status", "unaudited")
        if fps is None:
            fps, size = meta.fps, (meta.width, meta.height)
            out_size = video.working_size(meta.width, meta.height, params.video_max_side_px)
            min_frames = speed.floor_frames(params.min_episode_s, speed.export_fps(fps, factor))
            max_join_gap = int(round(params.max_join_gap_s * fps))
        elif (meta.fps, (meta.width, meta.height)) != (fps, size):
            raise InputError(
                episode_dir / "episode.json",
                f"{meta.fps} fps {meta.width}x{meta.height} differs from the "
                f"dataset's {fps} fps {size[0]}x{size[1]}; one LeRobot dataset has one rate and size",
            )
        if not mask.any():
            continue
        curated_frames += int(mask.sum())
        kept, short = episode_pieces(
            rendered, robot_dir, mask, factor, mode, emb, audit, out_size, max_join_gap, min_frames
        )
        pieces += kept
        dropped += short
    fps_out = speed.export_fps(fps or 1.0, factor)
    width, height = out_size if size else (2, 2)
    unaudited = sorted(e for e, s in audits.items() if s == "unaudited")
    extra = {
        "ego2robot": {
            "source": source,
            "morphology": morphology,
            "embodiment": emb,
            "prompt_template": params.prompt_template,
            "speed_factor": factor,
            "speed_mode": mode,
            "source_fps": fps,
            "source_episodes": len(items),
            "curated_frames": curated_frames,
            "min_episode_frames": min_frames,
            "max_join_gap_frames": max_join_gap,
            "short_episodes_dropped": {"episodes": len(dropped), "frames": int(sum(dropped))},
            "l3_status": {s: sum(v == s for v in audits.values()) for s in sorted(set(audits.values()))},
            "unaudited_episodes": unaudited,
        }
    }
    info = write_dataset(
        out_dir,
        pieces,
        fps=fps_out,
        video_key=VIDEO_KEY,
        features=FEATURES,
        width=width,
        height=height,
        video=params.video(),
        robot_type=morphology,
        chunks_size=params.chunks_size,
        data_files_size_in_mb=params.data_files_size_in_mb,
        video_files_size_in_mb=params.video_files_size_in_mb,
        extra_info=extra,
    )
    log.info(
        "export %s/%s: %d episodes, %d frames at %.3g fps from %d curated frames; %d episodes (%d frames) "
        "shorter than %s s dropped",
        source,
        morphology,
        info["total_episodes"],
        info["total_frames"],
        fps_out,
        curated_frames,
        len(dropped),
        sum(dropped),
        params.min_episode_s,
    )
    return info


def run_manifests(info_files: list[str], out_dir: str | Path, mix: Any) -> list[dict[str, Any]]:
    """Rule ``manifests``: ``<ratio name>.json`` and ``.md`` per ``mix.ratios`` entry; ``mix``
    is the ``mix`` section (``manifests.MixSettings``, or the mapping, typed here)."""
    from ego2robot.export import manifests
    from ego2robot.io.atomic import write_text_atomic
    from ego2robot.storage import workflow_path

    mix = manifests.mix_settings(mix)
    rows = []
    for info_file in info_files:
        try:
            info = json.loads(Path(info_file).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise InputError(info_file, f"not a readable info.json ({exc})") from None
        # a dataset's location as the workflow names it (data/export/...), also when the
        # job read a local copy of stored files (docs/storage.md)
        rows.append(manifests.dataset_entry(info, workflow_path(Path(info_file).parent.parent)))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    made = []
    for ratio in mix.ratios:
        m = manifests.manifest(ratio, rows, mix)
        write_text_atomic(out_dir / f"{ratio.name}.json", json.dumps(m, indent=1) + "\n")
        write_text_atomic(out_dir / f"{ratio.name}.md", manifests.summary_markdown(m))
        made.append(m)
    return made
