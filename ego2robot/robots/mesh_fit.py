"""Placing a package's meshes on this project's links (:func:`fit`, used by
:mod:`ego2robot.robots.meshes`).

The package model is posed like ours at q = 0 of ours, joint by joint. Each package arm joint
i gets a sign s_i (its axis against ours) and an offset c_i (its value where ours is 0) such
that the next joint's axis line (for the last joint: the jaw direction) of the package model
coincides with ours; a mesh then rides on our link i with a constant transform
(``meshes.kinematic_check`` measures how constant it is)."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from ego2robot.errors import ConfigError


def _children(model: mujoco.MjModel) -> dict[int, list[int]]:
    out: dict[int, list[int]] = {}
    for body in range(1, model.nbody):
        out.setdefault(int(model.body_parentid[body]), []).append(body)
    return out


def _depth_first_hinges(model: mujoco.MjModel) -> list[int]:
    children, order, stack = _children(model), [], [0]
    while stack:
        body = stack.pop()
        start, count = model.body_jntadr[body], model.body_jntnum[body]
        order.extend(range(start, start + count) if count > 0 else [])
        stack.extend(reversed(children.get(body, [])))
    return [j for j in order if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]


def _joint_ancestor(model: mujoco.MjModel, body: int) -> int:
    """The nearest joint at or above ``body`` (-1 if none): the joint that moves it."""
    while body > 0:
        if model.body_jntnum[body] > 0:
            return int(model.body_jntadr[body])
        body = int(model.body_parentid[body])
    return -1


def _side_of(name: str) -> str | None:
    name = name.split("/")[-1].lower()
    if "left" in name or name.startswith("l_") or name.endswith("finger1") or "joint1" in name:
        return "left"
    if "right" in name or name.startswith("r_") or name.endswith("finger2") or "joint2" in name:
        return "right"
    return None


def _pose(xpos: np.ndarray, xmat: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.asarray(xmat).reshape(3, 3), xpos
    return T


def _line_cost(p_a, a, p_b, b) -> float:
    """Angle (rad, sign-free) plus distance (m) between two lines."""
    angle = float(np.arccos(np.clip(abs(a @ b), 0.0, 1.0)))
    d = p_a - p_b
    return angle + float(np.linalg.norm(d - (d @ b) * b))


@dataclass
class Fit:
    """The package model posed like ours: per arm joint sign and offset, finger sides."""

    arm: list[int]  # package arm joint ids (first ``dof`` hinges)
    sign: np.ndarray
    offset: np.ndarray  # package joint value where ours is 0 (rad)
    finger_side: dict[int, str]  # package joint id below the hand → "left" / "right"
    root: np.ndarray  # world pose of the package model's arm root (its base)
    residual_mm: list[float] = field(default_factory=list)  # per joint: line distance after the fit
    residual_deg: list[float] = field(default_factory=list)


def _source_qpos(source: mujoco.MjModel, fit: Fit, q: np.ndarray) -> np.ndarray:
    qpos = source.qpos0.copy()
    qpos[source.jnt_qposadr[fit.arm]] = fit.sign * q + fit.offset
    return qpos


def _root_body(model: mujoco.MjModel, joint: int) -> int:
    body = int(model.jnt_bodyid[joint])
    while model.body_parentid[body] != 0:
        body = int(model.body_parentid[body])
    return body


def fit(ours: mujoco.MjModel, source: mujoco.MjModel, dof: int, prefix: str = "") -> Fit:
    """Sign and offset of each package arm joint so that the package model at
    ``sign · q + offset`` is posed like ours at ``q`` (module docstring)."""
    hinges = _depth_first_hinges(source)
    arm = hinges[:dof]
    below = [j for j in range(source.njnt) if j not in arm and _joint_ancestor(source, int(source.jnt_bodyid[j])) >= 0]
    last_body = int(source.jnt_bodyid[arm[-1]])
    finger_side: dict[int, str] = {}
    for j in below:
        body = int(source.jnt_bodyid[j])
        chain, b = [], body
        while b != last_body and b > 0:
            chain.append(source.body(b).name)
            b = int(source.body_parentid[b])
        side = next((s for s in map(_side_of, [source.joint(j).name, *chain]) if s), None)
        if side is None:
            raise ConfigError("meshes", f"cannot tell which finger package joint {source.joint(j).name!r} belongs to")
        finger_side[j] = side
    d_ours, d_src = mujoco.MjData(ours), mujoco.MjData(source)
    mujoco.mj_kinematics(ours, d_ours)
    root_body = _root_body(source, arm[0])
    ours_ids = [ours.joint(f"{prefix}joint{i}").id for i in range(1, dof + 1)]
    jaw_ours = d_ours.xmat[ours.body(f"{prefix}gripper").id].reshape(3, 3)[:, 1]
    sign, offset = np.ones(dof), np.zeros(dof)
    residual_mm, residual_deg = [], []
    grid = np.linspace(-np.pi, np.pi, 361)  # 1° steps; each minimum is refined ±0.01 rad
    geoms_by_side = {
        side: [g for g in range(source.ngeom) if _moving_joint(source, g, finger_side) in _joints_of(finger_side, side)]
        for side in ("left", "right")
    }

    def world(qpos):
        d_src.qpos[:] = qpos
        mujoco.mj_kinematics(source, d_src)
        T_root = _pose(d_src.xpos[root_body], d_src.xmat[root_body])
        return np.linalg.inv(T_root)

    fit_ = Fit(arm, sign, offset, finger_side, np.eye(4))

    def cost(i: int, c: float) -> float:
        offset[i] = c
        inv_root = world(_source_qpos(source, fit_, np.zeros(dof)))
        R, t = inv_root[:3, :3], inv_root[:3, 3]
        if i + 1 < dof:
            p = R @ d_src.xanchor[arm[i + 1]] + t
            a = R @ d_src.xaxis[arm[i + 1]]
            return _line_cost(p, a, d_ours.xanchor[ours_ids[i + 1]], d_ours.xaxis[ours_ids[i + 1]])
        centres = {s: np.mean([d_src.geom_xpos[g] for g in geoms_by_side[s]], axis=0) for s in geoms_by_side}
        jaw = R @ (centres["left"] - centres["right"])
        approach = d_ours.xmat[ours.body(f"{prefix}gripper").id].reshape(3, 3)[:, 2]
        jaw -= (jaw @ approach) * approach
        return 1.0 - float(jaw @ jaw_ours / np.linalg.norm(jaw))

    def candidates(i: int) -> list[tuple[float, float]]:
        """The equally good local minima of joint i's cost (lines also match after a half-turn)."""
        costs = np.array([cost(i, c) for c in grid])
        minima = [k for k in range(len(grid) - 1) if costs[k] <= costs[k - 1] and costs[k] <= costs[k + 1]]
        refined = []
        for k in minima:
            fine = np.linspace(grid[k] - 0.01, grid[k] + 0.01, 41)
            fine_costs = [cost(i, c) for c in fine]
            refined.append((min(fine_costs), float(fine[int(np.argmin(fine_costs))])))
        lowest = min(v for v, _ in refined)
        unique: dict[float, tuple[float, float]] = {}
        for v, c in refined:
            if v <= lowest + 2e-3:
                unique.setdefault(round(float(np.angle(np.exp(1j * c))), 2), (v, c))
        return list(unique.values())

    # Every branch of equally good choices is followed to the end of the chain; the chain
    # with the least total mismatch wins and, among equal ones, the one nearest the package's
    # own zero (both models' q = 0 then mean the same pose, the manufacturer's zero).
    chains: list[tuple[float, float, list[float]]] = []

    def search(i: int, chosen: list[float], total: float) -> None:
        offset[: len(chosen)] = chosen
        offset[len(chosen) :] = 0
        if i == dof:
            chains.append((total, float(sum(abs(np.angle(np.exp(1j * c))) for c in chosen)), list(chosen)))
            return
        for value, c in candidates(i):
            search(i + 1, [*chosen, c], total + value)
            offset[: len(chosen)] = chosen

    search(0, [], 0.0)
    best_total = min(t for t, _, _ in chains)
    _, _, best = min((c for c in chains if c[0] <= best_total + 2e-3), key=lambda c: c[1])
    offset[:] = best
    for i in range(dof):
        inv_root = world(_source_qpos(source, fit_, np.zeros(dof)))
        R, t = inv_root[:3, :3], inv_root[:3, 3]
        axis_src = R @ d_src.xaxis[arm[i]]
        sign[i] = 1.0 if axis_src @ d_ours.xaxis[ours_ids[i]] >= 0 else -1.0
        # this joint's own line against ours (what the fit could not remove)
        p, a = R @ d_src.xanchor[arm[i]] + t, axis_src
        b, q = d_ours.xaxis[ours_ids[i]], d_ours.xanchor[ours_ids[i]]
        dvec = p - q
        residual_mm.append(1000 * float(np.linalg.norm(dvec - (dvec @ b) * b)))
        residual_deg.append(float(np.degrees(np.arccos(np.clip(abs(a @ b), 0, 1)))))
    fit_.root = np.linalg.inv(world(_source_qpos(source, fit_, np.zeros(dof))))
    fit_.residual_mm, fit_.residual_deg = residual_mm, residual_deg
    return fit_


def _joints_of(finger_side: dict[int, str], side: str) -> set[int]:
    return {j for j, s in finger_side.items() if s == side}


def _moving_joint(model: mujoco.MjModel, geom: int, finger_side: dict[int, str]) -> int:
    """The finger joint (of ``finger_side``) that moves ``geom``, else -1."""
    body = int(model.geom_bodyid[geom])
    while body > 0:
        start, count = model.body_jntadr[body], model.body_jntnum[body]
        for j in range(start, start + count) if count > 0 else []:
            if j in finger_side:
                return j
        body = int(model.body_parentid[body])
    return -1


# --------------------------------------------------------------------------------------
# Which package geoms are drawn, and where they go in our model
