"""The base stage for one (episode, morphology): gripper trajectories → ``base.json``."""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from ego2robot.base_search import grid, keyframes, search
from ego2robot.base_search.grid import BaseSearchSettings, base_search_settings
from ego2robot.base_search.reach_map import load_reach_map
from ego2robot.geometry.rotations import matrix_to_quat_wxyz, quat_wxyz_to_matrix
from ego2robot.io import episode as episode_io
from ego2robot.io import tables
from ego2robot.io.atomic import write_text_atomic
from ego2robot.robots import ik
from ego2robot.robots.ik import IKSettings
from ego2robot.robots.registry import Robot, load_robot

log = logging.getLogger(__name__)
ARM_OF_SIDE = {"left": 0, "right": 1}  # arm index of a hand in a two-arm model


def world_tcp(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """(T, 4, 4) world TCP poses of one hand (NaN where not valid)."""
    n = len(arrays["frame"])
    T = np.full((n, 4, 4), np.nan)
    ok = arrays["valid"] & np.isfinite(arrays["position"]).all(axis=1) & np.isfinite(arrays["quat"]).all(axis=1)
    T[ok] = np.eye(4)
    T[ok, :3, :3] = quat_wxyz_to_matrix(arrays["quat"][ok])
    T[ok, :3, 3] = arrays["position"][ok]
    return T


def _mounts(robot: Robot) -> list[np.ndarray]:
    data = mujoco.MjData(robot.model)
    mujoco.mj_kinematics(robot.model, data)
    out = []
    for arm in robot.arms:
        body = robot.model.body(f"{arm.prefix}base").id
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = data.xmat[body].reshape(3, 3), data.xpos[body]
        out.append(T)
    return out


def _pose_json(T: np.ndarray) -> dict[str, Any]:
    return {
        "T_world_base": T.tolist(),
        "position": T[:3, 3].tolist(),
        "quat_wxyz": matrix_to_quat_wxyz(T[:3, :3]).tolist(),
    }


def _run(method: str, slots, reach_map, candidates, bs) -> search.ArmSearch:
    if candidates.count == 0:
        return search.ArmSearch([], candidates.generated, candidates.generated, 0)
    if method == "exhaustive":
        return search.exhaustive(slots, candidates, bs)
    return search.fast(slots, reach_map, candidates, bs)


def search_bases(
    robot: Robot,
    trajectories: dict[str, np.ndarray],
    T_world_cam: np.ndarray,
    bs: dict[str, Any] | BaseSearchSettings,
    ik_params: dict[str, Any] | IKSettings,
    reach_map=None,
    method: str | None = None,
) -> dict[str, Any]:
    """Base poses for the hands in ``trajectories`` (side → (T, 4, 4) world TCP, NaN = none);
    ``bs`` and ``ik_params``: the ``base_search`` and ``ik`` sections (or their typed objects)."""
    start = time.perf_counter()
    bs = base_search_settings(bs)
    ik_params = ik_params if isinstance(ik_params, IKSettings) else IKSettings.from_params(ik_params)
    method = method or bs.method
    reach = float(robot.facts["reach_m"])
    sides = [s for s in ("left", "right") if s in trajectories and np.isfinite(trajectories[s]).all(axis=(1, 2)).any()]
    valid = {s: np.isfinite(trajectories[s]).all(axis=(1, 2)) for s in sides}
    kf_frames = {
        s: keyframes.select_keyframes(trajectories[s][:, :3, 3], trajectories[s][:, :3, :3], valid[s], bs.max_keyframes)
        for s in sides
    }
    out: dict[str, Any] = {
        "morphology": robot.name,
        "method": method,
        "model": robot.source,
        "arms": {},
        "keyframes": {s: kf_frames[s].tolist() for s in sides},
        "reference_frame": {},
    }
    if not sides:
        out.update(feasible=False, reason="no valid gripper pose in any frame", seconds=time.perf_counter() - start)
        return out
    counts = {"generated": 0, "pruned": 0, "scored": 0, "abandoned": 0}
    if robot.facts["arms"] == 1:
        results, slots, candidates = {}, {}, {}
        for side in sides:
            ref = int(np.flatnonzero(valid[side])[0])
            out["reference_frame"][side] = ref
            candidates[side] = grid.candidate_bases(
                bs, reach, side, T_world_cam[ref], trajectories[side][valid[side], :3, 3]
            )
            slots[side] = search.Slot(search.KeyframeIK(robot, 0, bs, ik_params), trajectories[side][kf_frames[side]])
            results[side] = _run(method, [slots[side]], reach_map, candidates[side], bs)
            for key in counts:
                counts[key] += getattr(results[side], key)
        chosen = {s: results[s].top[0] if results[s].top else None for s in sides}
        if len(sides) == 2 and all(results[s].top for s in sides):
            a, b, checked = search.verify_pairs(
                robot,
                (slots["left"], slots["right"]),
                (results["left"], results["right"]),
                (candidates["left"], candidates["right"]),
                (trajectories["left"], trajectories["right"]),
                (kf_frames["left"], kf_frames["right"]),
            )
            chosen = {"left": a, "right": b}
            out["pairs_verified"] = checked
        for side in sides:
            best = chosen[side]
            if best is None:
                out["arms"][side] = {"feasible": False, "reason": "no candidate base survived pruning"}
                continue
            out["arms"][side] = {
                **_pose_json(candidates[side].T_world_base[best.index]),
                "fr": best.fr,
                "rho": best.rho,
                "score": best.score,
            }
    else:
        mounts = _mounts(robot)
        ref = int(min(np.flatnonzero(valid[s])[0] for s in sides))
        out["reference_frame"] = {s: ref for s in sides}
        points = np.concatenate([trajectories[s][valid[s], :3, 3] for s in sides])
        candidates = grid.candidate_bases(
            bs, reach, None, T_world_cam[ref], points, slack=max(np.linalg.norm(m[:3, 3]) for m in mounts)
        )
        slots = [
            search.Slot(
                search.KeyframeIK(robot, ARM_OF_SIDE[s], bs, ik_params),
                trajectories[s][kf_frames[s]],
                mounts[ARM_OF_SIDE[s]],
            )
            for s in sides
        ]
        result = _run(method, slots, reach_map, candidates, bs)
        for key in counts:
            counts[key] += getattr(result, key)
        best, checked = None, 0
        for scored in result.top:
            checked += 1
            if _two_arm_clear(robot, scored):
                best = scored
                break
        best = best or (result.top[0] if result.top else None)
        out["pairs_verified"] = checked
        if best is None:
            out["feasible"] = False
            out["reason"] = "no candidate base survived pruning"
        else:
            T_model = candidates.T_world_base[best.index]
            out["model_base"] = _pose_json(T_model)
            for s in sides:
                out["arms"][s] = {
                    **_pose_json(T_model @ mounts[ARM_OF_SIDE[s]]),
                    "fr": best.fr,
                    "rho": best.rho,
                    "score": best.score,
                }
    out["candidates"] = counts
    out.setdefault("feasible", all(a.get("fr", 0) > 0 for a in out["arms"].values()) and bool(out["arms"]))
    out["seconds"] = time.perf_counter() - start
    return out


def _two_arm_clear(robot: Robot, scored: search.Scored) -> bool:
    """No cross-arm contact with each keyframe solution (the other arm at home)."""
    data = mujoco.MjData(robot.model)
    return not any(np.isfinite(q).all() and ik.contacts(robot, q, data)[1] > 0 for q in scored.q_keyframes)


def run(
    episode_dir: str | Path,
    gripper_file: str | Path,
    reach_map_file: str | Path | None,
    morphology: str,
    out_file: str | Path,
    bs: dict[str, Any],
    ik_params: dict[str, Any],
) -> dict[str, Any]:
    """Write ``base.json`` for one (episode, morphology)."""
    bs = base_search_settings(bs)
    episode_dir = Path(episode_dir)
    meta = episode_io.read_meta(episode_dir)
    T_world_cam = tables.camera_poses(tables.read_table(episode_dir / "camera.parquet", tables.CAMERA_SCHEMA))
    gripper = tables.read_table(gripper_file, tables.GRIPPER_SCHEMA)
    trajectories = {side: world_tcp(tables.gripper_arrays(gripper, side)) for side in meta.hands}
    robot = load_robot(morphology)
    reach_map = load_reach_map(reach_map_file) if reach_map_file and bs.method == "fast" else None
    result = search_bases(robot, trajectories, T_world_cam, bs, ik_params, reach_map)
    result.update(source=meta.source, episode=meta.episode)
    # The search time goes to the log, not the file: base.json must be the same on every run.
    write_text_atomic(out_file, json.dumps({k: v for k, v in result.items() if k != "seconds"}, indent=1) + "\n")
    for side, arm in result["arms"].items():
        log.info(
            "%s %s arm: FR %.2f rho %.2f score %.3f",
            morphology,
            side,
            arm.get("fr", 0),
            arm.get("rho", 0),
            arm.get("score", float("nan")),
        )
    log.info("candidates %s in %.1f s", result.get("candidates"), result["seconds"])
    return result
