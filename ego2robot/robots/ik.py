"""Frame-by-frame IK of the TCP with mink (differential IK as a QP, App. A.4).

Each iteration solves for a joint velocity v minimising Σ‖J_task v − e_task‖²_W subject
to the joint limits (``mink.ConfigurationLimit``, passed as ``limits=``), then integrates
q ← q + v·dt. The tasks are one ``FrameTask`` per arm on its ``tcp`` site and, for 6-DOF
arms, a ``DampingTask`` that keeps steps small near singularities. 7-DOF arms have one
redundant DOF: their posture pull towards home is applied only in the null space of the
TCP Jacobian, Δq = (I − J⁺J) k (q_home − q), so it never fights the TCP task.

Continuous joints are wrapped to (−π, π] after every step. The gripper opening is not an
IK variable: it is written to the finger joints directly.

Errors are measured on the MuJoCo model: position ‖p_tcp − p_target‖ and orientation the
angle of R_tcpᵀ R_target.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mink
import mujoco
import numpy as np

from ego2robot.errors import ConfigError
from ego2robot.robots.robot import Robot
from ego2robot.settings import section

SOLVERS = ("piqp", "daqp", "quadprog")


@section("ik.home_blend")
@dataclass
class HomeBlendSettings:
    """``ik.home_blend``: A.1's blend of long gaps to the robot's home (:func:`ego2robot.action.gaps.home_blend_frames`)."""

    min_frames: int
    max_frames: int
    pos_weight: float
    rot_weight: float
    pos_step_m: float
    rot_step_deg: float


@section("ik")
@dataclass
class IKSection:
    """The ``ik`` section of ``params.yaml`` as written (no defaults: :mod:`ego2robot.settings`);
    :class:`IKSettings` is what the solver takes from it."""

    solver: str
    damping: float
    position_cost: float
    orientation_cost: float
    posture_cost: float
    max_iterations_per_frame: int
    tracking_stall_iterations: int
    tracking_start_iterations: int
    position_tolerance_m: float
    orientation_tolerance_rad: float
    home_blend: HomeBlendSettings


@dataclass(frozen=True)
class IKSettings:
    """The solver's options: the ``ik`` section's (:meth:`from_params`), which base search
    and tracking then adjust (``dataclasses.replace``). Only the fields no knob sets have
    defaults."""

    solver: str
    damping: float
    position_cost: float
    orientation_cost: float
    posture_cost: float
    max_iterations: int
    position_tolerance: float
    orientation_tolerance: float
    dt: float = 1.0  # full Gauss–Newton steps; the limits bound each step
    stall_iterations: int = 0  # >0: give up when the error has not dropped 1 % in that many steps
    null_space_posture: bool = True  # 7-DOF arms: pull towards home in the TCP null space

    @classmethod
    def from_params(cls, ik: dict[str, Any] | IKSection) -> IKSettings:
        """The options of the ``ik`` section (a mapping or its typed :class:`IKSection`)."""
        import qpsolvers

        ik = ik if isinstance(ik, IKSection) else IKSection.from_params(ik)
        if ik.solver not in qpsolvers.available_solvers:
            raise ConfigError(
                "ik.solver", f"QP backend {ik.solver!r} is not installed (have {qpsolvers.available_solvers})"
            )
        return cls(
            solver=ik.solver,
            damping=ik.damping,
            position_cost=ik.position_cost,
            orientation_cost=ik.orientation_cost,
            posture_cost=ik.posture_cost,
            max_iterations=ik.max_iterations_per_frame,
            position_tolerance=ik.position_tolerance_m,
            orientation_tolerance=ik.orientation_tolerance_rad,
        )


@dataclass
class IKResult:
    """Outcome of one solve: the configuration and the remaining TCP error per arm."""

    qpos: np.ndarray
    position_error: np.ndarray  # (arms,) m
    orientation_error: np.ndarray  # (arms,) rad
    iterations: int
    converged: bool


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Geodesic angle between two rotation matrices (rad)."""
    return float(np.arccos(np.clip((np.trace(R_a.T @ R_b) - 1.0) / 2.0, -1.0, 1.0)))


def wrap(q: np.ndarray) -> np.ndarray:
    """Angles to (−π, π]."""
    return np.pi - np.mod(np.pi - q, 2 * np.pi)


class TcpIK:
    """Differential IK of every arm's TCP of a :class:`Robot` (see the module docstring)."""

    def __init__(self, robot: Robot, settings: IKSettings, arms: list[int] | None = None) -> None:
        """IK of the TCPs of ``arms`` (indices into ``robot.arms``; default every arm)."""
        if settings.solver not in SOLVERS:
            raise ConfigError("ik.solver", f"must be one of {SOLVERS}, got {settings.solver!r}")
        self.robot = robot
        self.settings = settings
        self.model = robot.model
        self.arms = [robot.arms[i] for i in (range(len(robot.arms)) if arms is None else arms)]
        self.configuration = mink.Configuration(robot.model)
        self.frame_tasks = [
            mink.FrameTask(
                arm.tcp,
                "site",
                position_cost=settings.position_cost,
                orientation_cost=settings.orientation_cost,
                lm_damping=settings.damping,
            )
            for arm in self.arms
        ]
        self.redundant = robot.facts["dof"] >= 7
        self.tasks: list = list(self.frame_tasks)
        if not self.redundant:
            self.tasks.append(mink.DampingTask(robot.model, cost=settings.damping))
        self.limits = [mink.ConfigurationLimit(robot.model)]
        self._jac = np.zeros((6, robot.model.nv))
        self._home = robot.home_qpos()

    def errors(self, targets: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        data = self.configuration.data
        pos, rot = [], []
        for arm, T in zip(self.arms, targets):
            site = data.site(arm.tcp)
            pos.append(float(np.linalg.norm(site.xpos - T[:3, 3])))
            rot.append(rotation_angle(site.xmat.reshape(3, 3), T[:3, :3]))
        return np.array(pos), np.array(rot)

    def _null_space_posture(self, q: np.ndarray) -> np.ndarray:
        data = self.configuration.data
        for arm in self.arms:
            mujoco.mj_jacSite(self.model, data, self._jac[:3], self._jac[3:], self.model.site(arm.tcp).id)
            J = self._jac[:, arm.dofs]
            N = np.eye(len(arm.dofs)) - np.linalg.pinv(J) @ J
            q[arm.qpos] += N @ (self.settings.posture_cost * (self._home[arm.qpos] - q[arm.qpos]))
        return q

    def _finish_step(self, q: np.ndarray) -> np.ndarray:
        for arm in self.arms:
            arm_q = q[arm.qpos]
            arm_q[arm.continuous] = wrap(arm_q[arm.continuous])
            q[arm.qpos] = np.clip(arm_q, arm.lower, arm.upper)
        return q

    def solve(self, targets: list[np.ndarray], qpos: np.ndarray, max_iterations: int | None = None) -> IKResult:
        """Iterate from ``qpos`` towards the TCP ``targets`` (one 4×4 world pose per arm)."""
        s = self.settings
        iterations = max_iterations if max_iterations is not None else s.max_iterations
        for task, T in zip(self.frame_tasks, targets):
            task.set_target(mink.SE3.from_matrix(np.asarray(T, dtype=np.float64)))
        self.configuration.update(np.asarray(qpos, dtype=np.float64))
        pos, rot = self.errors(targets)
        done = 0
        history = [float(pos.sum() + rot.sum())]
        while done < iterations and not ((pos < s.position_tolerance).all() and (rot < s.orientation_tolerance).all()):
            if (
                s.stall_iterations
                and len(history) > s.stall_iterations
                and history[-1] > 0.99 * history[-1 - s.stall_iterations]
            ):
                break
            velocity = mink.solve_ik(
                self.configuration, self.tasks, s.dt, s.solver, damping=s.damping, limits=self.limits
            )
            q = self.configuration.integrate(velocity, s.dt)
            if self.redundant and s.null_space_posture:
                self.configuration.update(q)
                q = self._null_space_posture(q)
            self.configuration.update(self._finish_step(q))
            pos, rot = self.errors(targets)
            history.append(float(pos.sum() + rot.sum()))
            done += 1
        converged = bool((pos < s.position_tolerance).all() and (rot < s.orientation_tolerance).all())
        return IKResult(self.configuration.q.copy(), pos, rot, done, converged)


def forward_tcp(
    robot: Robot, qpos: np.ndarray, arms: list[int] | None = None, data: mujoco.MjData | None = None
) -> list[np.ndarray]:
    """World 4×4 TCP pose of every arm (or of ``arms``) at ``qpos`` (``data``: scratch to reuse)."""
    data = mujoco.MjData(robot.model) if data is None else data
    data.qpos[:] = qpos
    mujoco.mj_kinematics(robot.model, data)
    out = []
    for arm in robot.arms if arms is None else [robot.arms[i] for i in arms]:
        T = np.eye(4)
        T[:3, :3] = data.site(arm.tcp).xmat.reshape(3, 3)
        T[:3, 3] = data.site(arm.tcp).xpos
        out.append(T)
    return out


def contacts(robot: Robot, qpos: np.ndarray, data: mujoco.MjData | None = None) -> tuple[int, int]:
    """(self-collision contacts within an arm, contacts between different arms) at ``qpos``.

    Bodies sharing a joint are excluded by the model; everything else counts.
    """
    return count_contacts(robot.model, data or mujoco.MjData(robot.model), qpos)


def count_contacts(model: mujoco.MjModel, data: mujoco.MjData, qpos: np.ndarray) -> tuple[int, int]:
    """(contacts within one arm, contacts between arms) of any model whose arms' names
    carry a ``left/``-style prefix (unprefixed names belong to the single arm)."""
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    mujoco.mj_collision(model, data)
    same = cross = 0
    for contact in data.contact[: data.ncon]:
        b1 = model.body(model.geom_bodyid[contact.geom1]).name
        b2 = model.body(model.geom_bodyid[contact.geom2]).name
        if "/" not in b1 or b1.split("/")[0] == b2.split("/")[0]:
            same += 1
        else:
            cross += 1
    return same, cross


def solve_with_restarts(
    ik: TcpIK, targets: list[np.ndarray], start: np.ndarray, budget: int, rng: np.random.Generator, per_try: int = 25
) -> tuple[IKResult, int]:
    """Solve from ``start``, then from random in-limit seeds, until converged or ``budget``
    iterations are spent in total; returns the best result and the iterations used.

    Tries are short (``per_try``): a solve that has not converged in 25 steps is almost
    always stuck against a joint limit or in the wrong elbow/wrist branch, where a fresh
    seed is cheaper than more steps (measured in ``benchmarks/ik.py``)."""
    s = ik.settings
    used = 0
    best: IKResult | None = None
    seed = np.asarray(start, dtype=np.float64).copy()
    while used < budget:
        result = ik.solve(targets, seed, min(per_try, budget - used))
        used += max(result.iterations, 1)
        if best is None or result.position_error.sum() + 0.1 * result.orientation_error.sum() < (
            best.position_error.sum() + 0.1 * best.orientation_error.sum()
        ):
            best = result
        if result.converged:
            return result, used
        # Keep the arms that converged; re-seed the others.
        seed = result.qpos.copy()
        for arm, pos, rot in zip(ik.arms, result.position_error, result.orientation_error):
            if pos < s.position_tolerance and rot < s.orientation_tolerance:
                continue
            lo = np.where(arm.continuous, -np.pi, arm.lower)
            hi = np.where(arm.continuous, np.pi, arm.upper)
            seed[arm.qpos] = rng.uniform(lo, hi)
    assert best is not None
    return best, used


@dataclass
class Tracking:
    """Per-frame IK of a trajectory (T frames, A arms)."""

    qpos: np.ndarray  # (T, nq), gripper openings included
    position_error: np.ndarray  # (T, A) m
    orientation_error: np.ndarray  # (T, A) rad
    iterations: np.ndarray  # (T,)
    self_collision: np.ndarray  # (T,) bool, contacts within an arm
    cross_arm_contacts: np.ndarray  # (T,) int, contacts between arms


def track(
    ik: TcpIK,
    targets: np.ndarray,
    widths: np.ndarray,
    start: np.ndarray | None = None,
    start_budget: int = 0,
    seed: int = 0,
) -> Tracking:
    """Solve frame by frame, warm-starting each frame from the previous solution.

    ``targets`` is (T, A, 4, 4) world TCP poses for the solver's arms and ``widths`` (T, A)
    pad openings. A frame whose target holds NaN (no pose) keeps the previous configuration.
    With ``start_budget`` > 0 the first frame of every run of targets (the start, and after
    each gap) is solved with random restarts (:func:`solve_with_restarts`) up to that many
    steps: a warm start is only as good as the frame before it.
    """
    robot = ik.robot
    n = len(targets)
    arm_index = [robot.arms.index(arm) for arm in ik.arms]
    q = (robot.home_qpos() if start is None else np.asarray(start, float)).copy()
    data = mujoco.MjData(robot.model)
    rng = np.random.default_rng(seed)
    out = Tracking(
        np.empty((n, robot.model.nq)),
        np.full((n, len(ik.arms)), np.nan),
        np.full((n, len(ik.arms)), np.nan),
        np.zeros(n, int),
        np.zeros(n, bool),
        np.zeros(n, int),
    )
    fresh = True
    for t in range(n):
        if np.isfinite(targets[t]).all():
            if fresh and start_budget > 0:
                result, used = solve_with_restarts(ik, list(targets[t]), q, start_budget, rng)
                result.iterations = used
            else:
                result = ik.solve(list(targets[t]), q)
            fresh = False
            q = result.qpos
            out.position_error[t], out.orientation_error[t] = result.position_error, result.orientation_error
            out.iterations[t] = result.iterations
        else:
            fresh = True
        for k, index in enumerate(arm_index):
            if np.isfinite(widths[t, k]):
                robot.set_width(q, float(widths[t, k]), index)
        same, cross = contacts(robot, q, data)
        out.qpos[t], out.self_collision[t], out.cross_arm_contacts[t] = q, same > 0, cross
    return out
