"""Per-frame cost of the render stage against the bare renders Eq. 9 needs.

For a synthetic episode and each morphology, every frame is processed twice, back to back
in the same process so that drift and caching hit both alike:

- pipeline: warm-started IK of the frame's TCP target, the scene render (RGB, depth and
  segmentation, plus the arm/gripper masks), the scene depth and Eq. 9 compositing;
- baseline: three plain ``mujoco.Renderer`` calls (RGB, depth, segmentation) of the same
  model at the same resolution from the same camera.

The per-frame ratio pipeline / baseline is reported per morphology; the last line is the
median over all frames of all morphologies.

    python benchmarks/render.py [--robots panda viperx] [--episode right-000] [--width 320 --height 240] [--model builtin]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import ego2robot  # noqa: F401  (sets MUJOCO_GL before mujoco loads)

# isort: split
import mujoco
import numpy as np

from ego2robot import config
from ego2robot.action import stage as action_stage
from ego2robot.base_search import stage as base_stage
from ego2robot.base_search.reach_map import build_reach_map, save_reach_map
from ego2robot.io import tables
from ego2robot.io.visual import SceneDepth
from ego2robot.render import stage as render_stage
from ego2robot.render.camera import set_camera
from ego2robot.render.robot_render import RobotScene
from ego2robot.robots import ik
from ego2robot.robots.registry import load_robot
from ego2robot.sources import synthetic
from ego2robot.visual.composite import composite_depth_aware
from ego2robot.visual.depth_stage import support_plane

PARAMS = config.load_params()


def prepare(episode: str, width: int, height: int, work: Path):
    cfg = {**PARAMS["sources"]["synthetic"], "width": width, "height": height}
    ep = synthetic.generate(cfg, "synthetic", episode)
    synthetic.write_episode(ep, work / "episode")
    action_stage.run(work / "episode", work / "gripper.parquet", PARAMS["action"])
    return ep


def bench_robot(name: str, ep, work: Path, model: str) -> np.ndarray:
    robot = load_robot(name, prefer=model)
    base_file, map_file = work / f"{name}.json", work / f"{name}_reach.npz"
    cfg = PARAMS["base_search"]["reach_map"]
    save_reach_map(
        build_reach_map(
            robot, cfg["voxel_size_m"], cfg["orientation_bins"], cfg["roll_bins"], cfg["joint_samples"], cfg["seed"]
        ),
        map_file,
    )
    base_stage.run(
        work / "episode", work / "gripper.parquet", map_file, name, base_file, PARAMS["base_search"], PARAMS["ik"]
    )
    gripper = tables.read_table(work / "gripper.parquet", tables.GRIPPER_SCHEMA)
    hands = {s: tables.gripper_arrays(gripper, s) for s in ep.meta.hands}
    instances = render_stage.instances_from_base(robot, json.loads(base_file.read_text()), ep.meta.hands)
    if len(instances) != 1:
        raise SystemExit(f"{name}: benchmark needs one instance, got {len(instances)}")
    inst = instances[0]
    settings = ik.IKSettings.from_params(PARAMS["ik"])
    solver = ik.TcpIK(
        robot, replace(settings, stall_iterations=PARAMS["ik"]["tracking_stall_iterations"]), arms=inst.arms
    )
    T_base_world = np.linalg.inv(inst.T_world_base)
    targets = [T_base_world @ base_stage.world_tcp(hands[s]) for s in inst.sides]
    W, H = ep.meta.width, ep.meta.height
    plane = support_plane(work / "gripper.parquet", np.array([0.0, 0.0, 1.0]))
    scene_depth = SceneDepth("plane", normal=plane[0], offset=plane[1])
    K, comp = ep.meta.intrinsics, PARAMS["composite"]
    q = robot.home_qpos()
    ratios = []
    colour = None  # the real materials, as the render stage by default
    with (
        RobotScene(robot, {inst.prefix: inst.T_world_base}, W, H, PARAMS["render"], colour) as scene,
        mujoco.Renderer(scene.model, H, W) as bare,
    ):
        bare_data = mujoco.MjData(scene.model)
        for t in range(ep.meta.num_frames):
            T_cam = ep.animation.T_world_cam[t]
            frame_targets = [T[t] for T in targets]
            if not all(np.isfinite(T).all() for T in frame_targets):
                continue
            start = time.perf_counter()
            if not ratios:  # as the render stage does: the first frame from random restarts
                q = ik.solve_with_restarts(
                    solver, frame_targets, q, PARAMS["ik"]["tracking_start_iterations"], np.random.default_rng(0)
                )[0].qpos
            else:
                q = solver.solve(frame_targets, q).qpos
            rendered = scene.render(q, K, T_cam)
            D_scene = scene_depth.under(t, K, T_cam, rendered.gripper_mask)
            composite_depth_aware(
                ep.rendered.clean_plate[t],
                rendered.rgb,
                rendered.robot_mask,
                rendered.gripper_mask,
                D_scene,
                rendered.depth,
                ep.rendered.arm_mask[t],
                comp["hand_mask_dilation_kernel_px"],
                comp["hand_mask_dilation_iterations"],
                comp["depth_margin_m"],
            )
            pipeline = time.perf_counter() - start
            start = time.perf_counter()
            set_camera(scene.model, 0, K, T_cam, W, H)
            bare_data.qpos[:] = q
            mujoco.mj_kinematics(scene.model, bare_data)
            mujoco.mj_camlight(scene.model, bare_data)  # the camera's pose: without it nothing is in view
            bare.update_scene(bare_data, camera="view")
            bare.render()
            bare.enable_depth_rendering()
            bare.render()
            bare.disable_depth_rendering()
            bare.enable_segmentation_rendering()
            bare.render()
            bare.disable_segmentation_rendering()
            baseline = time.perf_counter() - start
            ratios.append(pipeline / baseline)
    return np.array(ratios)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["panda", "viperx", "ur5e"])
    parser.add_argument("--episode", default="right-000")
    parser.add_argument("--width", type=int, default=PARAMS["sources"]["synthetic"]["width"])
    parser.add_argument("--height", type=int, default=PARAMS["sources"]["synthetic"]["height"])
    parser.add_argument("--model", default=PARAMS["render"]["robot_model"], choices=["mesh", "builtin"])
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        ep = prepare(args.episode, args.width, args.height, work)
        everything = []
        print(f"{args.episode} {args.width}x{args.height}, {ep.meta.num_frames} frames, {args.model} models")
        print(f"{'robot':<12} {'frames':>6} {'median':>7} {'p90':>7}")
        for name in args.robots:
            ratios = bench_robot(name, ep, work, args.model)
            everything.append(ratios)
            print(f"{name:<12} {len(ratios):>6} {np.median(ratios):>7.2f} {np.percentile(ratios, 90):>7.2f}")
    print(f"render overhead_median={np.median(np.concatenate(everything)):.2f}")


if __name__ == "__main__":
    main()
