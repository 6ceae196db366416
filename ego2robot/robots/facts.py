"""Measured facts of a model, to check against ``robots/<name>.yaml`` (and Table 3).

- reach: the largest TCP distance from the arm's base origin over the joint limits,
  found by sampling configurations uniformly within the limits and refining the best
  ones by bounded local maximisation;
- stroke: the pad-to-pad gap at the gripper's joint limits, measured on the pad geoms
  (:func:`pad_gap`, which lives in :mod:`.robot` because the Menagerie loader calibrates
  the gripper with it);
- self-collision: MuJoCo contacts between bodies of one robot that the model does not
  exclude (bodies sharing a joint are excluded).
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.optimize import minimize

from ego2robot.robots.robot import Robot, pad_gap

__all__ = ["measured_reach", "pad_gap", "self_contacts", "tcp_distance"]  # pad_gap: re-exported from .robot


def tcp_distance(robot: Robot, data: mujoco.MjData, q: np.ndarray, arm: int = 0) -> float:
    a = robot.arms[arm]
    data.qpos[a.qpos] = q
    mujoco.mj_kinematics(robot.model, data)
    base = data.xpos[robot.model.body(f"{a.prefix}base").id]
    return float(np.linalg.norm(data.site(a.tcp).xpos - base))


def measured_reach(robot: Robot, samples: int = 4000, seed: int = 0, arm: int = 0) -> float:
    """Largest base-to-TCP distance over the joint limits (see module docstring)."""
    a = robot.arms[arm]
    data = mujoco.MjData(robot.model)
    data.qpos[:] = robot.home_qpos()
    lower = np.where(a.continuous, -np.pi, a.lower)
    upper = np.where(a.continuous, np.pi, a.upper)
    rng = np.random.default_rng(seed)
    qs = rng.uniform(lower, upper, (samples, len(lower)))
    distances = np.array([tcp_distance(robot, data, q, arm) for q in qs])
    best = qs[np.argsort(distances)[-8:]]
    reach = distances.max()
    for q0 in best:
        result = minimize(
            lambda q: -tcp_distance(robot, data, q, arm),
            q0,
            method="L-BFGS-B",
            bounds=list(zip(lower, upper)),
            options={"maxiter": 200},
        )
        reach = max(reach, -result.fun)
    return float(reach)


def self_contacts(robot: Robot, qpos: np.ndarray) -> list[tuple[str, str]]:
    """Pairs of bodies in contact at ``qpos`` (excluded pairs never appear)."""
    data = mujoco.MjData(robot.model)
    data.qpos[:] = qpos
    mujoco.mj_forward(robot.model, data)
    pairs = []
    for contact in data.contact[: data.ncon]:
        b1 = robot.model.body(robot.model.geom_bodyid[contact.geom1]).name
        b2 = robot.model.body(robot.model.geom_bodyid[contact.geom2]).name
        pairs.append((b1, b2))
    return pairs
