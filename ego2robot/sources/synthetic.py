"""The synthetic ego source: MuJoCo-rendered tabletop episodes with full ground truth.

The embedded default data of the demo, and the ground truth every later stage is tested
against. Each episode is generated from ``(seed, kind, index)`` alone, so it is the same on
every machine. ``kind`` is ``right``, ``left`` or ``bimanual``; episode ids are
``<kind>-<index:03d>``.

Writes the standard episode folder plus ``gt/``:

- ``gt/arm_mask.npz``: ``mask`` (T, H, W) bool, the person's visible pixels
- ``gt/object_mask.npz``: ``mask`` (T, H, W) bool, the objects' visible pixels, and ``held``
  (T,) bool, the frames where a hand carries an object (it moves only then)
- ``gt/clean_plate.npz``: ``rgb`` (T, H, W, 3) uint8, each frame rendered without the person
- ``gt/depth.npz``: ``depth_clean`` (T, H, W) uint16, z-depth of the scene without the
  person, and ``depth_person`` the same on the person's pixels (0 elsewhere, which keeps
  the file small); units of ``scale`` metres, 0 means no surface. :func:`read_ground_truth`
  rebuilds the full depth with the person.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ego2robot.errors import ConfigError
from ego2robot.geometry.camera import intrinsics_from_fovy, invert_transform, transform_points

# Listing the episodes runs in the main process of every Snakemake invocation (each DVC
# stage, each dry run); only generating one needs the simulator, the renderer and the
# writers (MuJoCo, SciPy, PyAV, pyarrow: ~1-2 s of imports), so those are imported there.
if TYPE_CHECKING:
    from ego2robot.io.episode import EpisodeMeta
    from ego2robot.sim.motion import Animation, EpisodePlan
    from ego2robot.sim.render import RenderedEpisode

KINDS = ("right", "left", "bimanual")
DEPTH_SCALE = 1e-4  # metres per unit of the stored uint16 depth
_EPISODE_ID = re.compile(r"^(right|left|bimanual)-(\d{3})$")


@dataclass
class SyntheticEpisode:
    """Everything one synthetic episode holds, in memory, before any encoding."""

    meta: EpisodeMeta
    plan: EpisodePlan
    animation: Animation
    rendered: RenderedEpisode
    keypoints_cam: dict[str, np.ndarray]  # side → (T, 21, 3), OpenCV camera frame


def list_episodes(cfg: dict[str, Any]) -> list[str]:
    """Episode ids of a synthetic source: ``episodes: {right: n, left: n, bimanual: n}``."""
    return [f"{kind}-{i:03d}" for kind in KINDS for i in range(int(cfg["episodes"].get(kind, 0)))]


def _parse_id(episode: str) -> tuple[str, int]:
    match = _EPISODE_ID.match(episode)
    if not match:
        raise ConfigError("sources.<synthetic>.episodes", f"no synthetic episode named {episode!r}")
    return match.group(1), int(match.group(2))


def generate(cfg: dict[str, Any], source: str, episode: str) -> SyntheticEpisode:
    """Plan, animate and render one episode in memory."""
    import mujoco

    from ego2robot.io import episode as episode_io
    from ego2robot.sim.motion import animate, plan_episode
    from ego2robot.sim.render import render_episode
    from ego2robot.sim.scene import build_scene

    kind, index = _parse_id(episode)
    width, height, fps = int(cfg["width"]), int(cfg["height"]), float(cfg["fps"])
    if width % 2 or height % 2:
        raise ConfigError(f"sources.{source}.width/height", f"must be even for H.264, got {width}x{height}")
    seed = np.random.SeedSequence([int(cfg["seed"]), KINDS.index(kind), index])
    rng = np.random.default_rng(seed)
    num_frames = max(1, int(round(float(cfg["duration_s"]) * fps)))
    plan = plan_episode(kind, rng, float(cfg["duration_s"]))
    animation = animate(plan, fps, num_frames)
    sides = tuple(sorted(animation.wrist))
    xml, assets = build_scene(sides, width, height, float(cfg["fovy_deg"]), rng)
    model = mujoco.MjModel.from_xml_string(xml, assets)
    rendered = render_episode(model, animation, width, height)
    T_cam_world = invert_transform(animation.T_world_cam)
    keypoints_cam = {}
    for side in sides:
        world = animation.keypoints_world(side)
        keypoints_cam[side] = np.stack([transform_points(T, kp) for T, kp in zip(T_cam_world, world)])
    K = intrinsics_from_fovy(width, height, float(cfg["fovy_deg"]))
    meta = episode_io.EpisodeMeta(
        source=source,
        episode=episode,
        fps=fps,
        width=width,
        height=height,
        num_frames=num_frames,
        instruction=plan.instruction,
        hands=list(sides),
        K=K.tolist(),
        has_sensor_depth=False,
        has_ground_truth=True,
        camera_motion="source",
        provenance={
            "adapter": "synthetic",
            "seed": int(cfg["seed"]),
            "kind": kind,
            "index": index,
            "frame_range": [0, num_frames],
        },
    )
    return SyntheticEpisode(meta, plan, animation, rendered, keypoints_cam)


def _depth_units(depth: np.ndarray) -> np.ndarray:
    units = np.round(np.nan_to_num(depth, nan=0.0, posinf=0.0) / DEPTH_SCALE)
    return np.clip(units, 0, np.iinfo(np.uint16).max).astype(np.uint16)


def write_episode(episode: SyntheticEpisode, out_dir: str | Path) -> None:
    """Write the episode folder atomically: it appears complete or not at all."""
    from ego2robot.io import episode as episode_io
    from ego2robot.io import tables
    from ego2robot.io.atomic import atomic_dir
    from ego2robot.io.video import write_video

    meta = episode.meta
    with atomic_dir(out_dir) as tmp:
        write_video(tmp / "rgb.mp4", iter(episode.rendered.rgb), meta.fps)
        tables.write_table(tmp / "camera.parquet", tables.camera_table(episode.animation.T_world_cam, meta.fps))
        valid = {side: np.ones(meta.num_frames, bool) for side in episode.keypoints_cam}
        tables.write_table(tmp / "hands.parquet", tables.hands_table(episode.keypoints_cam, valid))
        gt = tmp / "gt"
        gt.mkdir()
        episode_io.write_npz(gt / "arm_mask.npz", mask=episode.rendered.arm_mask)
        episode_io.write_npz(
            gt / "object_mask.npz", mask=episode.rendered.object_mask, held=held_frames(episode.animation)
        )
        episode_io.write_npz(gt / "clean_plate.npz", rgb=episode.rendered.clean_plate)
        episode_io.write_npz(
            gt / "depth.npz",
            depth_clean=_depth_units(episode.rendered.depth_clean),
            depth_person=_depth_units(np.where(episode.rendered.arm_mask, episode.rendered.depth, 0.0)),
            scale=np.float64(DEPTH_SCALE),
        )
        episode_io.write_meta(tmp, meta)


def held_frames(animation) -> np.ndarray:
    """(T,) bool: the frames where some object moves (a hand carries it: objects move only
    attached to a hand, from the end of the grasp to the release)."""
    T = len(animation.T_world_cam)
    out = np.zeros(T, bool)
    for poses in animation.object_poses.values():
        moved = np.abs(np.diff(poses[:, :3, 3], axis=0)).max(axis=1) > 1e-6
        out[1:] |= moved
        out[:-1] |= moved
    return out


def ingest(cfg: dict[str, Any], source: str, episode: str, out_dir: str | Path) -> None:
    """Generate and write one synthetic episode."""
    write_episode(generate(cfg, source, episode), out_dir)


def read_ground_truth(folder: str | Path) -> dict[str, np.ndarray]:
    """``gt/`` of a synthetic episode: ``arm_mask``, ``clean_plate``, ``depth``, ``depth_clean``
    (depths as float32 metres, 0 where no surface), and ``object_mask`` and ``held`` where the
    folder has them (written since issue 38)."""
    from ego2robot.io import episode as episode_io

    gt = Path(folder) / "gt"
    depth = episode_io.read_npz(gt / "depth.npz")
    scale = float(depth["scale"])
    mask = episode_io.read_npz(gt / "arm_mask.npz")["mask"]
    depth_clean = depth["depth_clean"].astype(np.float32) * scale
    out = {
        "arm_mask": mask,
        "clean_plate": episode_io.read_npz(gt / "clean_plate.npz")["rgb"],
        "depth": np.where(mask, depth["depth_person"].astype(np.float32) * scale, depth_clean),
        "depth_clean": depth_clean,
    }
    if (gt / "object_mask.npz").is_file():
        objects = episode_io.read_npz(gt / "object_mask.npz")
        out["object_mask"], out["held"] = objects["mask"], objects["held"]
    return out
