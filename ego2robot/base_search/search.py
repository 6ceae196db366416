"""Exhaustive and fast base search, and the joint verification of left–right pairs.

Score of a candidate base for one arm (Eq. 8): S = FR − w · |ρ̄ − ρ*|, FR the fraction of
keyframes whose TCP pose IK reaches (mink, ``ik_iterations`` iterations from home,
converged below ``ik_threshold`` in metres and radians), ρ̄ the mean keyframe distance from
the base over the reach r (w = 5.0, ρ* = 0.65).

- ``exhaustive``: IK on every keyframe of every surviving candidate.
- ``fast``: the reach map scores all candidates × keyframes at once (FR_map); candidates
  are then verified with exact IK in decreasing S_map = FR_map − w|ρ̄ − ρ*|. The reach
  penalty depends only on the base position, so 1 − w|ρ̄ − ρ*| bounds S from above: a
  candidate whose bound cannot enter the current top k is skipped, and a candidate is
  abandoned as soon as its remaining keyframes cannot lift it into the top k. Exact IK
  stops once the map says no remaining candidate can catch up (S_map below the k-th exact
  score by more than ``MAP_MARGIN``) or after ``MAX_EXACT`` candidates.

Bimanual episodes with a single-arm morphology keep the top k per arm and verify all k × k
pairs jointly: both arms' keyframes feasible as scored, and no contact between the two
robots at the keyframes (two instances of the model in one MuJoCo scene). The best pair by
summed score wins.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

import mujoco
import numpy as np

from ego2robot.base_search.grid import BaseSearchSettings, Candidates
from ego2robot.base_search.reach_map import ReachMap
from ego2robot.geometry.camera import invert_transform
from ego2robot.robots.ik import IKSettings, TcpIK, count_contacts
from ego2robot.robots.registry import Robot, attach_instances

MAP_MARGIN = 0.15
MAX_EXACT = 60
# A keyframe IK whose error has not dropped 1 % in 10 iterations is stuck (a joint limit or
# an unreachable pose): counting it infeasible then, rather than after all 100 iterations,
# changes no verdict in practice and is what keeps infeasible candidates cheap.
STALL_ITERATIONS = 10


@dataclass
class Scored:
    """One candidate's exact score."""

    index: int
    score: float
    fr: float
    rho: float
    q_keyframes: np.ndarray  # (K, nq) IK solutions (NaN rows where infeasible / not tried)


@dataclass
class ArmSearch:
    """Result of the search for one arm."""

    top: list[Scored]
    generated: int
    pruned: int
    scored: int
    abandoned: int = 0
    seconds: float = 0.0
    stats: dict = field(default_factory=dict)


class KeyframeIK:
    """IK of keyframe TCP poses relative to a candidate base, for one arm of a model."""

    def __init__(self, robot: Robot, arm: int, bs: BaseSearchSettings, ik_params: dict[str, Any] | IKSettings) -> None:
        settings = replace(
            ik_params if isinstance(ik_params, IKSettings) else IKSettings.from_params(ik_params),
            max_iterations=bs.ik_iterations,
            position_tolerance=bs.ik_threshold,
            orientation_tolerance=bs.ik_threshold,
            stall_iterations=STALL_ITERATIONS,
            null_space_posture=False,  # feasibility only: the posture is irrelevant here
        )
        self.robot = robot
        self.arm = arm
        self.ik = TcpIK(robot, settings, arms=[arm])
        self.home = robot.home_qpos()

    def solve(self, T_base_tcp: np.ndarray, start: np.ndarray | None = None) -> tuple[bool, np.ndarray]:
        result = self.ik.solve([T_base_tcp], self.home if start is None else start)
        return result.converged, result.qpos


@dataclass
class Slot:
    """One arm's part of a search: which arm of the model tracks which keyframes.

    ``mount`` is the arm's base in the model frame (identity for single-arm models)."""

    solver: KeyframeIK
    keyframes: np.ndarray  # (K, 4, 4) world TCP poses
    mount: np.ndarray = field(default_factory=lambda: np.eye(4))


def rho_bar(T_world_model: np.ndarray, slots: list[Slot], reach: float) -> np.ndarray:
    """(N,) mean keyframe distance from each arm's base over r, all slots together."""
    distances = []
    for slot in slots:
        base = (T_world_model @ slot.mount)[:, None, :3, 3]
        distances.append(np.linalg.norm(slot.keyframes[None, :, :3, 3] - base, axis=2))
    return np.concatenate(distances, axis=1).mean(axis=1) / reach


def _relative(T_world_base: np.ndarray, T_world_tcp: np.ndarray) -> np.ndarray:
    return invert_transform(T_world_base) @ T_world_tcp


def score_exact(
    slots: list[Slot], T_world_model: np.ndarray, rho: float, bs: BaseSearchSettings, floor: float = -np.inf
) -> tuple[Scored | None, int]:
    """Exact score over every slot's keyframes; ``None`` as soon as the candidate cannot
    beat ``floor`` whatever its remaining keyframes give."""
    penalty = bs.score_weight * abs(rho - bs.target_rho)
    total = sum(len(slot.keyframes) for slot in slots)
    nq = slots[0].solver.robot.model.nq
    q = np.full((total, nq), np.nan)
    feasible = tried = 0
    for slot in slots:
        previous = None  # keyframes are in time order: warm-start from the last solution
        for T in slot.keyframes:
            ok, qk = slot.solver.solve(_relative(T_world_model, T), previous)
            if not ok and previous is not None:  # a warm start can lead astray: retry from home
                ok, qk = slot.solver.solve(_relative(T_world_model, T))
            if ok:
                feasible += 1
                q[tried] = qk
                previous = qk
            tried += 1
            if (feasible + total - tried) / total - penalty <= floor:
                return None, tried
    fr = feasible / total
    return Scored(-1, fr - penalty, fr, rho, q), total


def exhaustive(slots: list[Slot], candidates: Candidates, bs: BaseSearchSettings) -> ArmSearch:
    """Score every surviving candidate with IK on every keyframe."""
    start = time.perf_counter()
    reach = float(slots[0].solver.robot.facts["reach_m"])
    rhos = rho_bar(candidates.T_world_base, slots, reach)
    scored = []
    for i, T in enumerate(candidates.T_world_base):
        result, _ = score_exact(slots, T, float(rhos[i]), bs)
        result.index = i
        scored.append(result)
    scored.sort(key=lambda s: -s.score)
    return ArmSearch(
        scored[: bs.top_k],
        candidates.generated,
        candidates.generated - candidates.count,
        candidates.count,
        0,
        time.perf_counter() - start,
    )


def map_feasibility(reach_map: ReachMap, slots: list[Slot], candidates: Candidates) -> np.ndarray:
    """(N,) FR estimated from the reach map for every candidate at once (all slots)."""
    T_model_world = invert_transform(candidates.T_world_base)
    hits = []
    for slot in slots:
        kf = slot.keyframes
        points = np.einsum("nij,kj->nki", T_model_world[:, :3, :3], kf[:, :3, 3]) + T_model_world[:, None, :3, 3]
        approach = np.einsum("nij,kj->nki", T_model_world[:, :3, :3], kf[:, :3, 0])
        jaw = np.einsum("nij,kj->nki", T_model_world[:, :3, :3], kf[:, :3, 2])
        hits.append(reach_map.lookup(slot.solver.arm, points, approach, jaw))
    return np.concatenate(hits, axis=1).mean(axis=1)


def fast(slots: list[Slot], reach_map: ReachMap, candidates: Candidates, bs: BaseSearchSettings) -> ArmSearch:
    """Reach-map ranking, then exact IK with the admissible bound (module docstring)."""
    start = time.perf_counter()
    reach = float(slots[0].solver.robot.facts["reach_m"])
    k_top = bs.top_k
    rhos = rho_bar(candidates.T_world_base, slots, reach)
    penalty = bs.score_weight * np.abs(rhos - bs.target_rho)
    bound = 1.0 - penalty
    s_map = map_feasibility(reach_map, slots, candidates) - penalty
    order = np.lexsort((-bound, -s_map))
    top: list[Scored] = []
    scored = abandoned = skipped = 0
    for i in order:
        floor = top[-1].score if len(top) >= k_top else -np.inf
        if len(top) >= k_top and (s_map[i] < floor - MAP_MARGIN or scored >= MAX_EXACT):
            break
        if bound[i] <= floor:
            skipped += 1
            continue
        result, _ = score_exact(slots, candidates.T_world_base[i], float(rhos[i]), bs, floor)
        scored += 1
        if result is None:
            abandoned += 1
            continue
        result.index = int(i)
        top = sorted([*top, result], key=lambda s: -s.score)[:k_top]
    pruned = candidates.generated - candidates.count
    return ArmSearch(
        top,
        candidates.generated,
        pruned,
        scored,
        abandoned,
        time.perf_counter() - start,
        {"bound_skipped": skipped, "map_ranked": int(candidates.count)},
    )


def two_instance_model(robot: Robot, T_left: np.ndarray, T_right: np.ndarray) -> mujoco.MjModel:
    """Two copies of a single-arm model at world poses ``T_left`` / ``T_right`` (prefixes
    ``left/`` and ``right/``), for cross-arm contact checks."""
    parent = mujoco.MjSpec()
    attach_instances(parent, robot, {"left/": T_left, "right/": T_right})
    return parent.compile()


def cross_contacts(model: mujoco.MjModel, nq: int, q_left: np.ndarray, q_right: np.ndarray) -> int:
    """Contacts between the two instances with the given per-instance joint vectors."""
    return count_contacts(model, mujoco.MjData(model), np.concatenate([q_left, q_right]))[1]


def verify_pairs(
    robot: Robot,
    slots: tuple[Slot, Slot],
    searches: tuple[ArmSearch, ArmSearch],
    candidates: tuple[Candidates, Candidates],
    trajectories: tuple[np.ndarray, np.ndarray],
    keyframe_frames: tuple[np.ndarray, np.ndarray],
) -> tuple[Scored, Scored, int]:
    """Best (left, right) pair among top-k × top-k by summed score with no contact between
    the two robots at any keyframe time of either arm (each arm posed by IK at that time);
    returns the pair and the number of pairs checked (all pairs when none is clear)."""
    nq = robot.model.nq
    home = robot.home_qpos()
    times = np.union1d(*keyframe_frames)
    cache: dict[tuple[int, int, int], np.ndarray] = {}

    def pose(arm: int, scored: Scored, t: int) -> np.ndarray:
        key = (arm, scored.index, int(t))
        if key not in cache:
            hits = np.flatnonzero(keyframe_frames[arm] == t)
            q = scored.q_keyframes[hits[0]] if len(hits) else np.full(nq, np.nan)
            if np.isnan(q).any() and np.isfinite(trajectories[arm][t]).all():
                T_base = candidates[arm].T_world_base[scored.index]
                ok, q = slots[arm].solver.solve(_relative(T_base, trajectories[arm][t]))
            cache[key] = np.where(np.isnan(q), home, q)
        return cache[key]

    left, right = searches
    pairs = sorted(((a, b) for a in left.top for b in right.top), key=lambda p: -(p[0].score + p[1].score))
    for checked, (a, b) in enumerate(pairs, start=1):
        model = two_instance_model(robot, candidates[0].T_world_base[a.index], candidates[1].T_world_base[b.index])
        if all(cross_contacts(model, nq, pose(0, a, t), pose(1, b, t)) == 0 for t in times):
            return a, b, checked
    return pairs[0][0], pairs[0][1], len(pairs)
