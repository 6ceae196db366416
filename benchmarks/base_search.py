"""Base search: exhaustive reference vs the fast reach-map path, on the same trajectories.

Cases: synthetic episodes (generated in memory from params.yaml's synthetic source) and
random feasible trajectories (a smooth joint-space motion of the robot at a random base,
so a base with FR = 1 exists), for Panda, UR5e, ViperX, Piper and Aloha-AgileX. For each
case both searches run in this process on the same candidates and keyframes; the table
gives both scores, their gap and the wall-time ratio. The last line is

    base_search speedup_median=<x> within_0.02=<fraction of cases> cases=<n>

The exhaustive side scores every surviving candidate (≈ 5,000 × 20 keyframes of IK), so a
full run takes hours; ``--quick`` runs the synthetic right-hand episode for ViperX and Piper
(about 6 minutes here).

    python benchmarks/base_search.py [--quick] [--robots panda piper]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ego2robot import config
from ego2robot.action.trajectory import align_hand
from ego2robot.base_search import reach_map as rm
from ego2robot.base_search import stage
from ego2robot.geometry.camera import look_at_rotation
from ego2robot.robots import ik
from ego2robot.robots.registry import load_robot
from ego2robot.sources import synthetic

ROBOTS = ["panda", "ur5e", "viperx", "piper", "aloha_agilex"]


def synthetic_case(params: dict, episode: str):
    cfg = {**params["sources"]["synthetic"], "width": 160, "height": 120}
    ep = synthetic.generate(cfg, "synthetic", episode)
    trajectories = {}
    for side, kp in ep.keypoints_cam.items():
        tr = align_hand(kp, np.ones(len(kp), bool), ep.animation.T_world_cam, side, ep.meta.fps, params["action"])
        T = np.full((len(kp), 4, 4), np.nan)
        T[tr.valid] = np.eye(4)
        T[tr.valid, :3, :3], T[tr.valid, :3, 3] = tr.rotation[tr.valid], tr.position[tr.valid]
        trajectories[side] = T
    return trajectories, ep.animation.T_world_cam


def random_case(robot, rng: np.random.Generator, frames: int = 90):
    """A feasible trajectory: smooth joint motion near home, the base 0.6 r in front of and
    below a static camera that looks at the motion."""
    q0 = robot.home_qpos()
    arm = robot.arms[0]
    span = np.where(arm.continuous, np.pi, np.minimum(arm.upper - arm.home, arm.home - arm.lower))
    amplitude = 0.35 * np.clip(span, 0, 1.0) * rng.uniform(0.3, 1.0, len(arm.qpos))
    phase = rng.uniform(0, 2 * np.pi, len(arm.qpos))
    t = np.linspace(0, 2 * np.pi, frames)
    T_world_tcp = np.empty((frames, 4, 4))
    for k in range(frames):
        q = q0.copy()
        q[arm.qpos] = np.clip(arm.home + amplitude * np.sin(t[k] + phase), arm.lower, arm.upper)
        T_world_tcp[k] = ik.forward_tcp(robot, q)[0]
    centre = T_world_tcp[:, :3, 3].mean(axis=0)
    camera = np.eye(4)
    camera[:3, 3] = centre + np.array([-0.45, 0.0, 0.45]) * robot.facts["reach_m"]
    camera[:3, :3] = look_at_rotation(centre - camera[:3, 3])
    side = "right" if robot.facts["arms"] == 1 else "left"
    return {side: T_world_tcp}, np.repeat(camera[None], frames, axis=0)


def run_case(robot, reach_map, trajectories, cameras, params):
    bs, ik_params = params["base_search"], params["ik"]
    start = time.perf_counter()
    fast = stage.search_bases(robot, trajectories, cameras, bs, ik_params, reach_map, "fast")
    fast_s = time.perf_counter() - start
    start = time.perf_counter()
    exact = stage.search_bases(robot, trajectories, cameras, bs, ik_params, None, "exhaustive")
    exact_s = time.perf_counter() - start
    score = lambda r: sum(a.get("score", -5.0) for a in r["arms"].values()) / max(len(r["arms"]), 1)  # noqa: E731
    return score(fast), score(exact), fast_s, exact_s, exact["candidates"]["scored"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--robots", nargs="*")
    parser.add_argument("--random-cases", type=int, default=2)
    parser.add_argument("--episodes", nargs="*", help="synthetic episodes (default: right-000 left-000 bimanual-000)")
    args = parser.parse_args()
    params = config.load_params()
    robots = args.robots or (["viperx", "piper"] if args.quick else ROBOTS)
    episodes = (
        args.episodes
        if args.episodes is not None
        else (["right-000"] if args.quick else ["right-000", "left-000", "bimanual-000"])
    )
    random_cases = 0 if args.quick else args.random_cases
    cfg = params["base_search"]["reach_map"]
    print(
        f"{'robot':13s} {'case':14s} {'fast':>7s} {'exhaust':>7s} {'gap':>6s} {'fast s':>7s} {'exh s':>7s} {'ratio':>7s} {'scored':>7s}"
    )
    ratios, within = [], []
    synthetic_cases = {e: synthetic_case(params, e) for e in episodes}
    for name in robots:
        robot = load_robot(name)
        reach_map = rm.build_reach_map(
            robot, cfg["voxel_size_m"], cfg["orientation_bins"], cfg["roll_bins"], cfg["joint_samples"], cfg["seed"]
        )
        rng = np.random.default_rng(7)
        cases = [(e, *synthetic_cases[e]) for e in episodes]
        cases += [(f"random-{i}", *random_case(robot, rng)) for i in range(random_cases)]
        for label, trajectories, cameras in cases:
            fast, exact, fast_s, exact_s, scored = run_case(robot, reach_map, trajectories, cameras, params)
            ratio = exact_s / max(fast_s, 1e-9)
            ratios.append(ratio)
            within.append(exact - fast <= 0.02)
            print(
                f"{name:13s} {label:14s} {fast:7.3f} {exact:7.3f} {exact - fast:6.3f} {fast_s:7.2f} {exact_s:7.1f} {ratio:7.0f} {scored:7d}",
                flush=True,
            )
    print(f"base_search speedup_median={np.median(ratios):.0f} within_0.02={np.mean(within):.2f} cases={len(ratios)}")


if __name__ == "__main__":
    main()
