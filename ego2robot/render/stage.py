"""The ``render`` stage of one (episode, morphology): IK tracking, robot rendering from the
episode's camera, and depth-aware compositing into the inpainted video (§3.2, App. A.4).

1. Instances: a two-arm morphology is one model at ``base.json``'s ``model_base``; a
   single-arm morphology gets one copy per hand at that hand's base.
2. IK per frame (:func:`ego2robot.robots.ik.track`, warm-started), with every TCP target
   taken into its instance's base frame: ``T_base_tcp = T_world_base⁻¹ · T_world_tcp``.
3. Large hand-tracking gaps (``gap == "large"`` in ``gripper.parquet``) go to the robot's
   home configuration with the App. A.1 blend (:func:`ego2robot.action.gaps.blend_gaps_to_home`),
   its length from the TCP distance and angle between the tracked pose at the gap's edge and
   the home TCP (:func:`ego2robot.action.gaps.home_blend_frames`).
4. Per frame: one scene update, RGB + depth + segmentation renders, Eq. 9 compositing over
   the inpainted frame with the scene depth; the facts L1 curation needs are recorded,
   among them ``person_fraction``: the share of the composite where the person prior still
   sees a person outside the drawn robot (:mod:`ego2robot.curation.person_check`).
5. The robot's own end-effector: the TCP pose each arm reached (forward kinematics of the
   tracked joints, world frame) and its pad opening, per hand, in ``joints.npz``
   (``tcp_world`` (T, 2, 4, 4) and ``gripper_width`` (T, 2), left then right, NaN where no
   arm follows that hand). The exported state and action come from these, so they describe
   the robot drawn in the video, not the human target it may have missed.
"""

from __future__ import annotations

import json
import logging
import time
from contextlib import nullcontext
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from ego2robot.action.gaps import LARGE, SMALL, blend_gaps_to_home, home_blend_frames, runs
from ego2robot.base_search.stage import ARM_OF_SIDE, world_tcp
from ego2robot.curation.person_check import PersonCheck, PersonVisibleSettings
from ego2robot.curation.person_check import skipped as person_skipped
from ego2robot.errors import InputError
from ego2robot.geometry.camera import invert_transform
from ego2robot.io import episode as episode_io
from ego2robot.io import tables, video
from ego2robot.io import visual as visual_io
from ego2robot.io.episode import write_npz
from ego2robot.progress import progress
from ego2robot.render.robot_render import RenderSettings, RobotScene, robot_colour
from ego2robot.robots import ik as ik_lib
from ego2robot.robots.registry import Robot, load_robot
from ego2robot.visual.composite import CompositeSettings, composite_depth_aware

log = logging.getLogger(__name__)


@dataclass
class Instance:
    """One copy of the robot model in the scene and the hands its arms follow."""

    prefix: str
    T_world_base: np.ndarray
    arms: list[int]  # indices into robot.arms
    sides: list[str]  # the hand each of those arms follows


def instances_from_base(robot: Robot, base: dict[str, Any], sides: list[str]) -> list[Instance]:
    """The robot copies of ``base.json`` for the hands in ``sides`` that have a base."""
    arms = base.get("arms", {})
    if robot.facts["arms"] == 2:
        if "model_base" not in base:
            return []
        tracked = [s for s in sides if s in arms and "T_world_base" in arms[s]]
        return [
            Instance(
                "robot/", np.asarray(base["model_base"]["T_world_base"]), [ARM_OF_SIDE[s] for s in tracked], tracked
            )
        ]
    out = []
    for side in sides:
        if side in arms and "T_world_base" in arms[side]:
            prefix = "robot/" if len(sides) == 1 else f"{side}/"
            out.append(Instance(prefix, np.asarray(arms[side]["T_world_base"]), [0], [side]))
    return out


@dataclass
class InstanceMotion:
    qpos: np.ndarray  # (T, nq) of the robot model
    position_error: np.ndarray  # (T, arms) m, NaN where not tracked
    home: np.ndarray  # (T,) bool, in a large gap (home blend)


def track_instance(
    robot: Robot,
    instance: Instance,
    hands: dict[str, dict[str, np.ndarray]],
    settings: ik_lib.IKSettings,
    home_blend: dict[str, Any],
    start_budget: int = 0,
) -> InstanceMotion:
    """IK of one instance over the episode, then the home blend over large gaps."""
    T_base_world = invert_transform(instance.T_world_base)
    n = len(next(iter(hands.values()))["frame"])
    targets = np.full((n, len(instance.arms), 4, 4), np.nan)
    widths = np.full((n, len(instance.arms)), np.nan)
    for k, side in enumerate(instance.sides):
        T = world_tcp(hands[side])
        ok = np.isfinite(T).all(axis=(1, 2))
        targets[ok, k] = T_base_world @ T[ok]
        widths[ok, k] = hands[side]["width"][ok]
    solver = ik_lib.TcpIK(robot, settings, arms=instance.arms)
    result = ik_lib.track(solver, targets, widths, start_budget=start_budget)
    qpos = result.qpos.copy()
    home_q = robot.home_qpos()
    home_tcp = ik_lib.forward_tcp(robot, home_q)
    in_gap = np.zeros(n, bool)
    for k, (arm_index, side) in enumerate(zip(instance.arms, instance.sides)):
        large = np.asarray(hands[side]["gap"] == LARGE) | ~np.isfinite(targets[:, k]).all(axis=(1, 2))
        if not large.any():
            continue
        in_gap |= large
        arm = robot.arms[arm_index]
        columns = np.concatenate([arm.qpos, arm.finger_qpos])
        frames = []
        for start, end in runs(large):
            edges = [targets[start - 1, k] if start > 0 else None, targets[end, k] if end < n else None]
            frames.append(tuple(_blend_length(edge, home_tcp[arm_index], home_blend) for edge in edges))
        qpos[:, columns] = blend_gaps_to_home(qpos[:, columns], large, home_q[columns], frames)
        result.position_error[large, k] = np.nan
    return InstanceMotion(qpos, result.position_error, in_gap)


def achieved_width(arm, qpos: np.ndarray) -> np.ndarray:
    """Pad opening (m) of ``arm``'s gripper for each row of ``qpos``: the inverse of
    :meth:`ego2robot.robots.robot.Arm.finger_values` on the finger joint that moves most."""
    span = arm.finger_open - arm.finger_closed
    j = int(np.argmax(np.abs(span)))
    lo, hi = arm.width_range
    if abs(span[j]) < 1e-12 or hi <= lo:
        return np.full(len(qpos), float(lo))
    s = (qpos[:, arm.finger_qpos[j]] - arm.finger_closed[j]) / span[j]
    return lo + np.clip(s, 0.0, 1.0) * (hi - lo)


def eef_of_hands(
    robot: Robot, instances: list[Instance], motions: list[InstanceMotion], n: int
) -> tuple[np.ndarray, np.ndarray]:
    """(``tcp_world`` (n, 2, 4, 4), ``gripper_width`` (n, 2)), hands in ``tables.HANDS`` order:
    ``T_world_tcp = T_world_base · T_base_tcp(q_t)`` for every arm that follows a hand."""
    tcp_world = np.full((n, len(tables.HANDS), 4, 4), np.nan)
    width = np.full((n, len(tables.HANDS)), np.nan)
    data = mujoco.MjData(robot.model)
    for inst, motion in zip(instances, motions):
        hand_columns = [tables.HANDS.index(side) for side in inst.sides]
        for t in range(n):
            tcp_world[t, hand_columns] = inst.T_world_base @ np.stack(
                ik_lib.forward_tcp(robot, motion.qpos[t], inst.arms, data)
            )
        for arm_index, side in zip(inst.arms, inst.sides):
            width[:, tables.HANDS.index(side)] = achieved_width(robot.arms[arm_index], motion.qpos)
    return tcp_world, width


def _blend_length(edge: np.ndarray | None, home_tcp: np.ndarray, p: dict[str, Any]) -> int:
    if edge is None or not np.isfinite(edge).all():
        return 0
    return home_blend_frames(
        float(np.linalg.norm(edge[:3, 3] - home_tcp[:3, 3])),
        ik_lib.rotation_angle(edge[:3, :3], home_tcp[:3, :3]),
        min_frames=p["min_frames"],
        max_frames=p["max_frames"],
        position_weight=p["pos_weight"],
        rotation_weight=p["rot_weight"],
        position_step_m=p["pos_step_m"],
        rotation_step_deg=p["rot_step_deg"],
    )


def _scene_contacts(
    robot: Robot,
    scene: RobotScene,
    instances: list[Instance],
    motions: list[InstanceMotion],
    q_scene: np.ndarray,
    t: int,
    data: dict[str, mujoco.MjData],
) -> tuple[int, int]:
    """(self-collision contacts, cross-arm contacts) of frame ``t``."""
    if len(instances) == 1:  # one model: its own arm prefixes tell the arms apart
        return ik_lib.contacts(robot, motions[0].qpos[t], data["robot"])
    return ik_lib.count_contacts(scene.model, data["scene"], q_scene)


def render_episode(
    episode_dir: str | Path,
    gripper_file: str | Path,
    base_file: str | Path,
    masks_file: str | Path,
    inpaint_file: str | Path,
    depth_file: str | Path,
    morphology: str,
    out_dir: str | Path,
    params: dict[str, Any],
) -> dict[str, Any]:
    """Write ``composite.mp4``, ``joints.npz`` and ``frames.parquet`` into ``out_dir``."""
    start = time.perf_counter()
    episode_dir, out_dir = Path(episode_dir), Path(out_dir)
    meta = episode_io.read_meta(episode_dir)
    T_world_cam = tables.camera_poses(tables.read_table(episode_dir / "camera.parquet", tables.CAMERA_SCHEMA))
    gripper = tables.read_table(gripper_file, tables.GRIPPER_SCHEMA)
    hands = {side: tables.gripper_arrays(gripper, side) for side in meta.hands}
    try:
        base = json.loads(Path(base_file).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(base_file, f"not a readable base.json ({exc})") from None
    masks = visual_io.open_masks(masks_file)  # packed: one frame unpacked at a time
    inpainted = visual_io.read_inpainted(inpaint_file)
    scene_depth = visual_io.read_depth(depth_file)
    n, H, W = meta.num_frames, meta.height, meta.width
    for name, shape in ((masks_file, masks.shape), (inpaint_file, inpainted.shape)):
        if shape != (n, H, W):
            raise InputError(name, f"holds {shape}, the episode is ({n}, {H}, {W})")
    render = RenderSettings.from_params(params["render"])
    robot = load_robot(morphology, prefer=render.robot_model)  # same kinematics either way
    instances = instances_from_base(robot, base, meta.hands)
    # An unreachable target stops improving within a few steps; stop there.
    settings = replace(
        ik_lib.IKSettings.from_params(params["ik"]), stall_iterations=params["ik"]["tracking_stall_iterations"]
    )
    motions = [
        track_instance(
            robot, inst, hands, settings, params["ik"]["home_blend"], params["ik"]["tracking_start_iterations"]
        )
        for inst in instances
    ]
    colour = robot_colour(meta.source, meta.episode, morphology, render) if render.colour_randomisation else None
    comp = CompositeSettings.from_params(params["composite"])
    facts = _FrameFacts(n, meta.hands)
    q_all = np.concatenate([m.qpos for m in motions], axis=1) if motions else np.zeros((n, 0))
    for k, side in enumerate(meta.hands):
        facts.detected[:, k] = hands[side]["detected"]
        facts.interpolated[:, k] = (np.asarray(hands[side]["gap"]) == SMALL) & ~facts.detected[:, k]
    for inst, motion in zip(instances, motions):
        for k, side in enumerate(inst.sides):
            facts.tracking_error[:, meta.hands.index(side)] = motion.position_error[:, k]
        facts.home_blend |= motion.home
    bases = {inst.prefix: inst.T_world_base for inst in instances}
    person_visible = PersonVisibleSettings.from_params(params["person_visible"])
    skip_person = person_skipped(person_visible, meta.source, meta.provenance)
    scene_context = RobotScene(robot, bases, W, H, render, colour) if instances else nullcontext()
    with scene_context as scene, PersonCheck(person_visible, skip_person) as person_check:
        data = {"robot": mujoco.MjData(robot.model)}
        if scene is not None:
            data["scene"] = mujoco.MjData(scene.model)

        def composited():
            frames = progress(
                video.iter_frames(episode_dir / "rgb.mp4"), total=n, desc=f"render {meta.episode} {morphology}"
            )
            for t, frame in enumerate(frames):
                if t >= n:
                    break
                background = inpainted.apply(t, frame)
                if scene is None:
                    facts.person_fraction[t] = person_check(background, None)
                    yield background
                    continue
                rendered = scene.render(q_all[t], meta.intrinsics, T_world_cam[t])
                D_scene = scene_depth.under(t, meta.intrinsics, T_world_cam[t], rendered.gripper_mask)
                out, shown = composite_depth_aware(
                    background,
                    rendered.rgb,
                    rendered.robot_mask,
                    rendered.gripper_mask,
                    D_scene,
                    rendered.depth,
                    masks[t],
                    comp.hand_mask_dilation_kernel_px,
                    comp.hand_mask_dilation_iterations,
                    comp.depth_margin_m,
                )
                facts.robot_pixels[t] = int(rendered.robot_mask.sum())
                facts.gripper_pixels[t] = int(rendered.gripper_mask.sum())
                facts.visible_pixels[t] = int(shown.sum())
                facts.person_fraction[t] = person_check(out, shown)
                contacts = _scene_contacts(robot, scene, instances, motions, q_all[t], t, data)
                facts.self_contacts[t], facts.cross_arm_contacts[t] = contacts
                yield out

        count = video.write_video(out_dir / "composite.mp4", composited(), meta.fps)
    if count != n:
        raise InputError(episode_dir / "rgb.mp4", f"decoded {count} frames, episode.json says {n}")
    facts.mask_fraction = facts.robot_pixels / float(H * W)
    names = [scene.model.joint(j).name for j in range(scene.model.njnt)] if scene is not None else []
    tcp_world, gripper_width = eef_of_hands(robot, instances, motions, n)
    write_npz(
        out_dir / "joints.npz",
        qpos=q_all.astype(np.float64),
        joint_names=np.array(names, dtype=np.str_),
        tcp_world=tcp_world,
        gripper_width=gripper_width,
    )
    tables.write_table(out_dir / "frames.parquet", facts.table(meta.hands))
    summary = {
        "frames": n,
        "instances": [i.prefix for i in instances],
        "seconds": time.perf_counter() - start,
        "visible_frames": int((facts.visible_pixels > 0).sum()),
    }
    log.info("render %s: %s", morphology, summary)
    return summary


class _FrameFacts:
    """Per-frame facts for L1 curation (``frames.parquet``)."""

    def __init__(self, n: int, sides: list[str]) -> None:
        self.detected = np.zeros((n, len(sides)), bool)
        self.interpolated = np.zeros((n, len(sides)), bool)  # inside a short gap A.1 interpolates
        self.tracking_error = np.full((n, len(sides)), np.nan)
        self.home_blend = np.zeros(n, bool)
        self.robot_pixels = np.zeros(n, np.int64)
        self.gripper_pixels = np.zeros(n, np.int64)
        self.visible_pixels = np.zeros(n, np.int64)
        self.mask_fraction = np.zeros(n)
        self.self_contacts = np.zeros(n, np.int64)
        self.cross_arm_contacts = np.zeros(n, np.int64)
        self.person_fraction = np.zeros(n)

    def table(self, sides: list[str]):
        return tables.render_frames_table(self, sides)
