"""Optional mesh models from a local MuJoCo Menagerie checkout (``MENAGERIE_ROOT``).

The built-in models stay the default. When ``MENAGERIE_ROOT`` names a Menagerie checkout
that holds a morphology with a parallel gripper, :func:`load_menagerie` loads it and
re-derives the ``tcp`` site the same way as the built-in models: at the midpoint between
the two jaw pads (the distal geoms of the two finger bodies), with x along the approach
(hand origin → pad midpoint), z along the jaw travel (right pad → left pad) and y = z × x.
Nothing is downloaded; a robot the checkout lacks is a clear error.

The arm joints are the first ``dof`` hinge joints of the kinematic tree (depth first); the
finger joints are the remaining joints below the last arm joint. The gripper opening is
mapped to the finger joints by measuring the pad gap at both ends of their range
(linear in between, checked by the same stroke test as the built-in models).
"""

from __future__ import annotations

import logging
import os
from itertools import product
from pathlib import Path

import mujoco
import numpy as np

from ego2robot import config
from ego2robot.errors import ConfigError, InputError
from ego2robot.robots.robot import Arm, Robot, pad_gap

log = logging.getLogger(__name__)

# Menagerie folders and scene-free model files of the morphologies it ships with a
# parallel gripper (single arm; the Aloha model holds two ViperX-class arms).
MENAGERIE_FILES = {
    "panda": "franka_emika_panda/panda.xml",
    "xarm7": "ufactory_xarm7/xarm7.xml",
    "viperx": "trossen_vx300s/vx300s.xml",
    "widowx": "trossen_wx250s/wx250s.xml",
    "piper": "agilex_piper/piper.xml",
    "arx_l5": "arx_l5/arx_l5.xml",
    "yam": "i2rt_yam/yam.xml",
}


def menagerie_path(name: str, root: str | Path | None = None) -> Path | None:
    """The Menagerie model file of ``name`` under ``root`` (default ``MENAGERIE_ROOT``)."""
    root = root or os.environ.get("MENAGERIE_ROOT")
    if not root or name not in MENAGERIE_FILES:
        return None
    path = Path(root) / MENAGERIE_FILES[name]
    return path if path.is_file() else None


def _children(model: mujoco.MjModel) -> dict[int, list[int]]:
    out: dict[int, list[int]] = {}
    for body in range(1, model.nbody):
        out.setdefault(int(model.body_parentid[body]), []).append(body)
    return out


def _depth_first_joints(model: mujoco.MjModel) -> list[int]:
    children = _children(model)
    order, stack = [], [0]
    while stack:
        body = stack.pop()
        start, count = model.body_jntadr[body], model.body_jntnum[body]
        order.extend(range(start, start + count) if count > 0 else [])
        stack.extend(reversed(children.get(body, [])))
    return order


def _subtree(model: mujoco.MjModel, root: int) -> list[int]:
    children = _children(model)
    out, stack = [], [root]
    while stack:
        body = stack.pop()
        out.append(body)
        stack.extend(children.get(body, []))
    return out


def _distal_geom_centre(model, data, bodies: list[int], hand_origin: np.ndarray) -> np.ndarray:
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies]
    if not geoms:
        raise InputError("menagerie", f"finger bodies {bodies} have no geoms")
    distances = [np.linalg.norm(data.geom_xpos[g] - hand_origin) for g in geoms]
    return data.geom_xpos[geoms[int(np.argmax(distances))]].copy()


def derive_tcp(model: mujoco.MjModel, dof: int) -> tuple[list[int], list[int], int, np.ndarray, np.ndarray]:
    """Arm joints, finger joints, hand body, and the TCP pose (position, rotation) in the
    hand body's frame, from the model's structure (see the module docstring)."""
    hinges = [j for j in _depth_first_joints(model) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    if len(hinges) < dof:
        raise InputError("menagerie", f"model has {len(hinges)} hinge joints, expected at least {dof}")
    arm = hinges[:dof]
    hand = int(model.jnt_bodyid[arm[-1]])
    below = set(_subtree(model, hand)) - {hand}
    fingers = [j for j in range(model.njnt) if model.jnt_bodyid[j] in below][:2]
    if len(fingers) != 2:
        raise InputError(
            "menagerie", f"expected two finger joints below body {model.body(hand).name!r}, found {len(fingers)}"
        )
    data = mujoco.MjData(model)
    for j in fingers:
        data.qpos[model.jnt_qposadr[j]] = model.jnt_range[j].mean()
    mujoco.mj_kinematics(model, data)
    origin = data.xpos[hand]
    pads = [_distal_geom_centre(model, data, _subtree(model, int(model.jnt_bodyid[j])), origin) for j in fingers]
    centre = 0.5 * (pads[0] + pads[1])
    jaw = pads[0] - pads[1]
    jaw /= np.linalg.norm(jaw)
    approach = centre - origin
    approach -= (approach @ jaw) * jaw
    approach /= np.linalg.norm(approach)
    R_world = np.stack([approach, np.cross(jaw, approach), jaw], axis=1)
    R_hand = data.xmat[hand].reshape(3, 3)
    return arm, fingers, hand, R_hand.T @ (centre - origin), R_hand.T @ R_world


def load_menagerie(name: str, root: str | Path | None = None) -> Robot:
    """A Menagerie model of ``name`` with a re-derived ``tcp`` site."""
    facts = config.robot_facts(name)
    path = menagerie_path(name, root)
    if path is None:
        raise ConfigError(
            "MENAGERIE_ROOT", f"no Menagerie model of {name!r} found (looked for {MENAGERIE_FILES.get(name)})"
        )
    spec = mujoco.MjSpec.from_file(str(path))
    arm_ids, finger_ids, hand, position, rotation = derive_tcp(spec.compile(), facts["dof"])
    model0 = spec.compile()
    body = spec.body(model0.body(hand).name)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rotation.reshape(-1))
    body.add_site(name="tcp", pos=position, quat=quat, size=[0.006, 0, 0], group=4)
    model = spec.compile()
    names = [model.joint(j).name for j in arm_ids]
    continuous = np.array([not model.jnt_limited[j] for j in arm_ids])
    arm = Arm(
        prefix="",
        joints=names,
        qpos=model.jnt_qposadr[arm_ids].copy(),
        dofs=model.jnt_dofadr[arm_ids].copy(),
        fingers=[model.joint(j).name for j in finger_ids],
        finger_qpos=model.jnt_qposadr[finger_ids].copy(),
        tcp="tcp",
        home=np.deg2rad(np.asarray(facts["home_deg"], float)),
        lower=np.where(continuous, -np.inf, model.jnt_range[arm_ids, 0]),
        upper=np.where(continuous, np.inf, model.jnt_range[arm_ids, 1]),
        continuous=continuous,
    )
    robot = Robot(name, facts, model, [arm], "menagerie", path)
    _calibrate_fingers(robot, finger_ids)
    log.info("robot %s: Menagerie model %s (tcp re-derived at the pad midpoint)", name, path)
    return robot


def _calibrate_fingers(robot: Robot, finger_ids: list[int]) -> None:
    """Name the distal finger geoms as pads and find the finger values of the narrowest and
    widest opening among the ends of the finger joints' ranges."""
    model = robot.model
    arm = robot.arms[0]
    data = mujoco.MjData(model)
    data.qpos[:] = robot.home_qpos()
    mujoco.mj_kinematics(model, data)
    origin = data.xpos[model.site_bodyid[model.site("tcp").id]]
    pads = []
    for j in finger_ids:
        bodies = _subtree(model, int(model.jnt_bodyid[j]))
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies]
        pads.append(model.geom(max(geoms, key=lambda g: np.linalg.norm(data.geom_xpos[g] - origin))).name)
    arm.pads = (pads[0], pads[1])
    ends = [model.jnt_range[j] for j in finger_ids]
    options = []
    for choice in product((0, 1), repeat=2):
        q = np.array([ends[0][choice[0]], ends[1][choice[1]]])
        arm.finger_closed = arm.finger_open = q
        arm.width_range = (0.0, 0.0)
        options.append((pad_gap(robot, 0.0), q))
    (w_lo, q_lo), (w_hi, q_hi) = min(options, key=lambda o: o[0]), max(options, key=lambda o: o[0])
    arm.finger_closed, arm.finger_open, arm.width_range = q_lo, q_hi, (w_lo, w_hi)
