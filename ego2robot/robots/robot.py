"""A loaded morphology: the :class:`Robot` (its facts, MuJoCo model and arms), each
:class:`Arm`'s joint, TCP and gripper names, and :func:`pad_gap`, the gripper opening
measured on the pad geoms.

The bottom of the robots package: it imports nothing from it. :mod:`.menagerie` (which
calibrates a Menagerie gripper with :func:`pad_gap`) and :mod:`.registry` build robots;
:mod:`.facts` and :mod:`.ik` measure and move them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np


@dataclass
class Arm:
    """One arm of a model: joint names/indices, TCP site, gripper joints, home."""

    prefix: str  # "" for single-arm models, "left/" or "right/"
    joints: list[str]
    qpos: np.ndarray  # qpos addresses of the arm joints
    dofs: np.ndarray  # dof addresses of the arm joints
    fingers: list[str]
    finger_qpos: np.ndarray
    tcp: str  # site name
    home: np.ndarray  # (dof,) radians
    lower: np.ndarray
    upper: np.ndarray
    continuous: np.ndarray  # (dof,) bool
    pads: tuple[str, str] = ("pad_left", "pad_right")  # geoms whose inner faces grip
    # Finger joint values at the narrowest and widest opening, and those openings (m):
    # the width maps linearly between them (built-in models: q = width / 2).
    finger_closed: np.ndarray = field(default_factory=lambda: np.zeros(2))
    finger_open: np.ndarray = field(default_factory=lambda: np.zeros(2))
    width_range: tuple[float, float] = (0.0, 0.0)

    def finger_values(self, width: float) -> np.ndarray:
        lo, hi = self.width_range
        s = 0.0 if hi <= lo else (np.clip(width, lo, hi) - lo) / (hi - lo)
        return (1 - s) * self.finger_closed + s * self.finger_open


@dataclass
class Robot:
    """A loaded morphology."""

    name: str
    facts: dict
    model: mujoco.MjModel
    arms: list[Arm]
    source: str  # "builtin" or "menagerie"
    path: Path = field(default_factory=Path)

    def home_qpos(self) -> np.ndarray:
        """Home configuration of every arm, grippers fully open."""
        q = self.model.qpos0.copy()
        for arm in self.arms:
            q[arm.qpos] = arm.home
            q[arm.finger_qpos] = arm.finger_open
        return q

    def set_width(self, qpos: np.ndarray, width: float, arm: int = 0) -> None:
        """Set the pad-to-pad opening (m) of one arm's gripper, clipped to its stroke."""
        qpos[self.arms[arm].finger_qpos] = self.arms[arm].finger_values(width)


def pad_gap(robot: Robot, width: float, arm: int = 0) -> float:
    """Distance between the inner faces of the two pads when the width is commanded."""
    a = robot.arms[arm]
    data = mujoco.MjData(robot.model)
    data.qpos[:] = robot.home_qpos()
    robot.set_width(data.qpos, width, arm)
    mujoco.mj_kinematics(robot.model, data)
    jaw = data.site(a.tcp).xmat.reshape(3, 3)[:, 2]
    faces = []
    for pad, sign in zip(a.pads, (1.0, -1.0)):
        g = robot.model.geom(pad)
        centre = data.geom_xpos[g.id] @ jaw
        half = robot.model.geom_size[g.id] @ np.abs(data.geom_xmat[g.id].reshape(3, 3).T @ jaw)
        faces.append(centre - sign * half)
    return float(faces[0] - faces[1])
