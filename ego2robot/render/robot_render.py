"""Rendering the robot from the episode's camera: RGB, depth and masks in three passes.

A :class:`RobotScene` holds one MuJoCo model with the robot instance(s) bolted at their
world base poses and a camera that :func:`ego2robot.render.camera.set_camera` points like
the source camera each frame. One scene update per frame serves three renders — RGB,
depth, segmentation — with sites and collision geoms hidden. The segmentation splits the
robot's pixels into the gripper (geoms in the subtree of each ``gripper`` body, i.e. the
flange and fingers) and the arm body, which Eq. 9 treats differently.

Colour randomisation (App. A.6): one HSV colour per (source, episode, morphology), drawn
deterministically — H ~ U(0, 1), S ~ U(0.3, 1), V ~ U(0.4, 1) — and applied to every link.
"""

from __future__ import annotations

import colorsys
import hashlib
from dataclasses import dataclass

import mujoco
import numpy as np

from ego2robot.render.camera import set_camera
from ego2robot.robots.mjcf import COLLISION_GROUP, VISUAL_GROUP
from ego2robot.robots.registry import Robot, attach_instances


def robot_colour(source: str, episode: str, morphology: str, render: dict) -> np.ndarray:
    """The App. A.6 colour (RGB in [0, 1]) of one rendered robot, deterministic."""
    digest = hashlib.sha256(f"{render['colour_seed']}|{source}|{episode}|{morphology}".encode()).digest()
    rng = np.random.default_rng(int.from_bytes(digest[:8], "little"))
    h = rng.uniform(*render["hue_range"])
    s = rng.uniform(*render["saturation_range"])
    v = rng.uniform(*render["value_range"])
    return np.array(colorsys.hsv_to_rgb(h, s, v))


@dataclass
class Frame:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 z-depth, m (far where nothing)
    robot_mask: np.ndarray  # (H, W) bool
    gripper_mask: np.ndarray  # (H, W) bool


class RobotScene:
    """The robot instance(s) at world base poses, seen by a configurable camera."""

    def __init__(self, robot: Robot, bases: dict[str, np.ndarray], width: int, height: int, render: dict,
                 colour: np.ndarray | None = None) -> None:  # fmt: skip
        """``bases``: prefix → world 4×4 base pose; single-arm bimanual scenes pass
        ``{"left/": T_l, "right/": T_r}``, a single instance ``{"robot/": T}``."""
        spec = mujoco.MjSpec()
        spec.stat.extent = 2.0
        spec.visual.global_.offwidth, spec.visual.global_.offheight = width, height
        spec.visual.map.znear = render["znear_m"] / spec.stat.extent
        spec.visual.map.zfar = render["zfar_m"] / spec.stat.extent
        spec.visual.quality.offsamples = 0
        spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
        spec.visual.headlight.diffuse = [0.55, 0.55, 0.55]
        attach_instances(spec, robot, bases)
        spec.worldbody.add_camera(name="view")
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.width, self.height = width, height
        self.prefixes = list(bases)
        m = self.model
        robot_geoms = np.flatnonzero(m.geom_group == VISUAL_GROUP)
        gripper_bodies = {b for b in range(m.nbody) if m.body(b).name.split("/")[-1] == "gripper"}
        subtree = set()
        for b in range(m.nbody):
            a = b
            while a > 0:
                if a in gripper_bodies:
                    subtree.add(b)
                    break
                a = m.body_parentid[a]
        # Per-geom class, indexed by the segmentation's object id (+1, so that -1 = nothing
        # maps to 0): 0 not robot, 1 arm body, 2 gripper.
        self.geom_class = np.zeros(m.ngeom + 1, np.uint8)
        self.geom_class[robot_geoms + 1] = 1
        self.geom_class[[g + 1 for g in robot_geoms if m.geom_bodyid[g] in subtree]] = 2
        if colour is not None:
            m.geom_rgba[robot_geoms, :3] = colour
        self.option = mujoco.MjvOption()
        for group in (COLLISION_GROUP, 4):
            self.option.geomgroup[group] = 0
        self.option.sitegroup[:] = 0
        # Only geoms are drawn, so every segmentation id is a geom id (or -1 for nothing).
        for flag in (mujoco.mjtVisFlag.mjVIS_TENDON, mujoco.mjtVisFlag.mjVIS_SKIN, mujoco.mjtVisFlag.mjVIS_FLEXVERT,
                     mujoco.mjtVisFlag.mjVIS_FLEXEDGE, mujoco.mjtVisFlag.mjVIS_FLEXFACE, mujoco.mjtVisFlag.mjVIS_FLEXSKIN):
            self.option.flags[flag] = 0  # fmt: skip
        self.renderer = mujoco.Renderer(m, height, width)

    def close(self) -> None:
        self.renderer.close()

    def render(self, qpos: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray) -> Frame:
        """One frame with the robot at ``qpos`` (the scene's joint vector)."""
        set_camera(self.model, 0, K, T_world_cam, self.width, self.height)
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        r = self.renderer
        r.update_scene(self.data, camera="view", scene_option=self.option)
        rgb = r.render()  # each call returns a new array
        r.enable_depth_rendering()
        depth = r.render()
        r.disable_depth_rendering()
        r.enable_segmentation_rendering()
        seg = r.render()
        r.disable_segmentation_rendering()
        label = self.geom_class[seg[..., 0] + 1]
        return Frame(rgb, depth, label > 0, label == 2)
