"""Rendering the robot from the episode's camera: RGB, depth and masks in two passes.

A :class:`RobotScene` holds one MuJoCo model with the robot instance(s) bolted at their
world base poses and a camera that :func:`ego2robot.render.camera.set_camera` points like
the source camera each frame. One scene update per frame serves two renders, with sites
and collision geoms hidden: a shaded pass whose colour and depth buffers are both read
back (``mujoco.Renderer`` renders once per buffer), and a segmentation pass. The
segmentation splits the robot's pixels into the gripper (geoms in the subtree of each
``gripper`` body, i.e. the flange and fingers) and the arm body, which Eq. 9 treats
differently.

Depth comes from the depth buffer, which MuJoCo fills with reversed Z (see
:func:`linear_depth`).

Colour randomisation (App. A.6), when ``render.colour_randomisation`` is on: one HSV colour
per (source, episode, morphology), drawn deterministically — H ~ U(0, 1), S ~ U(0.3, 1),
V ~ U(0.4, 1) — and applied to every visual geom. Off (the default) the robot keeps its
real materials (``render.robot_model: mesh``) or its built-in colours.
"""

from __future__ import annotations

import colorsys
import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from ego2robot.render.camera import set_camera
from ego2robot.robots.mjcf import VISUAL_GROUP
from ego2robot.robots.registry import Robot, attach_instances
from ego2robot.settings import section


@section("render")
@dataclass
class RenderSettings:
    """The ``render`` section of ``params.yaml`` (no defaults: :mod:`ego2robot.settings`)."""

    robot_model: str  # "mesh" (real meshes where a morphology has them) or "builtin"
    colour_randomisation: bool  # A.6: one colour per rendered robot (false: the real materials)
    hue_range: tuple[float, float]
    saturation_range: tuple[float, float]
    value_range: tuple[float, float]
    colour_seed: int  # mixed with (source, episode, morphology)
    hide_groups: list[int]  # MuJoCo geom groups not drawn
    znear_m: float
    zfar_m: float


def render_settings(render: Mapping[str, Any] | RenderSettings) -> RenderSettings:
    """``render`` (the whole section) typed; a typed one as it is."""
    return render if isinstance(render, RenderSettings) else RenderSettings.from_params(render)


def robot_colour(source: str, episode: str, morphology: str, render: RenderSettings | Mapping[str, Any]) -> np.ndarray:
    """The App. A.6 colour (RGB in [0, 1]) of one rendered robot, deterministic."""
    render = render_settings(render)
    digest = hashlib.sha256(f"{render.colour_seed}|{source}|{episode}|{morphology}".encode()).digest()
    rng = np.random.default_rng(int.from_bytes(digest[:8], "little"))
    h = rng.uniform(*render.hue_range)
    s = rng.uniform(*render.saturation_range)
    v = rng.uniform(*render.value_range)
    return np.array(colorsys.hsv_to_rgb(h, s, v))


@dataclass
class Frame:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 z-depth, m (far where nothing)
    robot_mask: np.ndarray  # (H, W) bool
    gripper_mask: np.ndarray  # (H, W) bool


class RobotScene:
    """The robot instance(s) at world base poses, seen by a configurable camera.

    It owns a GL context: use it as a context manager (``with RobotScene(...) as scene:``),
    which closes it on leaving the block, or call :meth:`close`. Rendering after that
    raises RuntimeError; ``model`` and ``data`` stay usable.
    """

    def __init__(
        self,
        robot: Robot,
        bases: dict[str, np.ndarray],
        width: int,
        height: int,
        render: RenderSettings | Mapping[str, Any],
        colour: np.ndarray | None = None,
    ) -> None:
        """``bases``: prefix → world 4×4 base pose; single-arm bimanual scenes pass
        ``{"left/": T_l, "right/": T_r}``, a single instance ``{"robot/": T}``."""
        render = render_settings(render)
        spec = mujoco.MjSpec()
        spec.stat.extent = 2.0
        spec.visual.global_.offwidth, spec.visual.global_.offheight = width, height
        spec.visual.map.znear = render.znear_m / spec.stat.extent
        spec.visual.map.zfar = render.zfar_m / spec.stat.extent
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
        for group in render.hide_groups:  # render.hide_groups: the collision geoms (3) and the TCP sites' group (4)
            self.option.geomgroup[group] = 0
        self.option.sitegroup[:] = 0
        # Only geoms are drawn, so every segmentation id is a geom id (or -1 for nothing).
        for flag in (
            mujoco.mjtVisFlag.mjVIS_TENDON,
            mujoco.mjtVisFlag.mjVIS_SKIN,
            mujoco.mjtVisFlag.mjVIS_FLEXVERT,
            mujoco.mjtVisFlag.mjVIS_FLEXEDGE,
            mujoco.mjtVisFlag.mjVIS_FLEXFACE,
            mujoco.mjtVisFlag.mjVIS_FLEXSKIN,
        ):
            self.option.flags[flag] = 0
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.camera.fixedcamid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "view")
        self.scene = mujoco.MjvScene(m, maxgeom=10000)
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self.gl = mujoco.GLContext(width, height)
        self.gl.make_current()
        self.context = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        self.context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR  # reversed Z: 0 is far
        extent = m.stat.extent
        self.znear, self.zfar = m.vis.map.znear * extent, m.vis.map.zfar * extent

    def close(self) -> None:
        """Free the GL context (idempotent)."""
        if self.context is not None:
            self.gl.make_current()
            self.context.free()
            self.gl.free()
            self.context = None

    def __enter__(self) -> RobotScene:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def render(self, qpos: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray) -> Frame:
        """One frame with the robot at ``qpos`` (the scene's joint vector)."""
        if self.context is None:
            raise RuntimeError("RobotScene.render called after close()")
        set_camera(self.model, 0, K, T_world_cam, self.width, self.height)
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        mujoco.mjv_updateScene(
            self.model, self.data, self.option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL, self.scene
        )
        self.gl.make_current()
        rgb = np.empty((self.height, self.width, 3), np.uint8)
        window_depth = np.empty((self.height, self.width), np.float32)
        ids = np.empty((self.height, self.width, 3), np.uint8)
        flags = self.scene.flags
        segment, idcolour = mujoco.mjtRndFlag.mjRND_SEGMENT, mujoco.mjtRndFlag.mjRND_IDCOLOR
        flags[segment] = flags[idcolour] = 0
        mujoco.mjr_render(self.rect, self.scene, self.context)
        mujoco.mjr_readPixels(rgb, window_depth, self.rect, self.context)
        flags[segment] = flags[idcolour] = 1
        mujoco.mjr_render(self.rect, self.scene, self.context)
        mujoco.mjr_readPixels(ids, None, self.rect, self.context)
        flags[segment] = flags[idcolour] = 0
        # OpenGL's rows run bottom-up.
        rgb, window_depth, ids = rgb[::-1].copy(), window_depth[::-1], ids[::-1]
        depth = linear_depth(window_depth, self.znear, self.zfar)
        label = self._segment_classes()[_segment_ids(ids)]
        return Frame(rgb, depth, label > 0, label == 2)

    def _segment_classes(self) -> np.ndarray:
        """Class (0 nothing, 1 arm body, 2 gripper) per segmentation id of the current scene;
        id 0 is the background, id k + 1 the scene's k-th geom."""
        classes = np.zeros(self.scene.ngeom + 1, np.uint8)
        for k in range(self.scene.ngeom):
            geom = self.scene.geoms[k]
            if geom.segid >= 0 and geom.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                classes[geom.segid + 1] = self.geom_class[geom.objid + 1]
        return classes


def _segment_ids(ids: np.ndarray) -> np.ndarray:
    """(H, W) segmentation id from the ID-colour pass's RGB (24-bit little-endian)."""
    ids = ids.astype(np.int32)
    return ids[..., 0] | (ids[..., 1] << 8) | (ids[..., 2] << 16)


def linear_depth(window_depth: np.ndarray, znear: float, zfar: float) -> np.ndarray:
    """Eye-space distance along the optical axis (m) from MuJoCo's reversed-Z depth buffer.

    MuJoCo's offscreen buffer stores w = 1 at the near plane n and w = 0 at the far plane f
    (reversed Z, ``mjDEPTH_ZEROFAR``), hyperbolic in between: w = n (f − z) / (z (f − n))
    for a surface at distance z. Solving for z,

        z = f n / (n + w (f − n)),

    evaluated in float64 (float32 loses millimetres at arm's length). Pixels where nothing
    was drawn (w = 0) come out at ``zfar``.
    """
    n, f = float(np.float32(znear)), float(np.float32(zfar))
    return (f * n / (n + window_depth.astype(np.float64) * (f - n))).astype(np.float32)
