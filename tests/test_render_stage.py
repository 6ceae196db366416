"""The render stage: IK tracking with the home blend over large gaps, and a whole episode
rendered and composited with its L1 facts."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from ego2robot import config
from ego2robot.action import stage as action_stage
from ego2robot.base_search import stage as base_stage
from ego2robot.geometry.rotations import matrix_to_quat_wxyz
from ego2robot.io import tables, video
from ego2robot.io import visual as visual_io
from ego2robot.render import stage
from ego2robot.robots import ik
from ego2robot.robots.registry import load_robot
from ego2robot.sources import synthetic
from ego2robot.visual import depth_stage
from ego2robot.visual.removal import stage as inpaint_stage

PARAMS = config.load_params()


def _write_masks(path, masks: np.ndarray) -> None:
    """``masks.npz`` as the masks stage writes it (packed bits)."""
    visual_io.write_mask_bits(path, visual_io.pack(masks), masks.shape[2])


def _hand_arrays(robot, frames: int, gap: slice) -> dict[str, np.ndarray]:
    """A reachable TCP trajectory of ``robot`` at the origin with a large gap over ``gap``."""
    arm = robot.arms[0]
    t = np.linspace(0, np.pi, frames)
    position, quat = np.empty((frames, 3)), np.empty((frames, 4))
    for k in range(frames):
        q = robot.home_qpos()
        q[arm.qpos] = np.clip(arm.home + 0.3 * np.sin(t[k] + np.arange(len(arm.qpos))), arm.lower, arm.upper)
        T = ik.forward_tcp(robot, q)[0]
        position[k], quat[k] = T[:3, 3], matrix_to_quat_wxyz(T[:3, :3])
    valid = np.ones(frames, bool)
    valid[gap] = False
    labels = np.full(frames, "none", dtype=object)
    labels[gap] = "large"
    return {
        "frame": np.arange(frames),
        "position": position,
        "quat": quat,
        "width": np.full(frames, 0.03),
        "valid": valid,
        "detected": valid.copy(),
        "gap": labels,
    }


def test_large_gap_goes_home_with_a_smooth_blend():
    robot = load_robot("viperx")
    hands = {"right": _hand_arrays(robot, 200, slice(30, 170))}
    instance = stage.Instance("robot/", np.eye(4), [0], ["right"])
    settings = ik.IKSettings.from_params(PARAMS["ik"])
    motion = stage.track_instance(robot, instance, hands, settings, PARAMS["ik"]["home_blend"])
    arm = robot.arms[0]
    assert motion.home[30:170].all() and not motion.home[:30].any() and not motion.home[170:].any()
    assert np.allclose(motion.qpos[100, arm.qpos], arm.home)  # the middle of a long gap is home
    assert not np.allclose(motion.qpos[31, arm.qpos], arm.home)  # its edges blend
    tracked = np.r_[0:30, 170:200]
    assert np.nanmax(motion.position_error[tracked]) < 2e-3
    assert np.isnan(motion.position_error[30:170]).all()
    # the blend eases out of the last tracked pose and back: no jump at either edge
    steps = np.abs(np.diff(motion.qpos[25:175][:, arm.qpos], axis=0)).max()
    assert steps < 0.2


@pytest.fixture(scope="module")
def rendered_episode(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("render")
    cfg = {**PARAMS["sources"]["synthetic"], "width": 160, "height": 120, "duration_s": 3.0}
    episode = synthetic.generate(cfg, "synthetic", "right-000")
    folder = tmp / "episode"
    synthetic.write_episode(episode, folder)
    action_stage.run(folder, tmp / "gripper.parquet", PARAMS["action"])
    bs = {
        **PARAMS["base_search"],
        "method": "exhaustive",
        "max_keyframes": 8,
        "lateral_reach_fractions": [0.3, 0.5],
        "forward_reach_fractions": [0.1, 0.3],
        "vertical_reach_fractions": [0.0, -0.2],
        "pitch_deg": [45],
        "yaw_deg": [0],
        "roll_deg": [0],
    }
    base_stage.run(folder, tmp / "gripper.parquet", None, "viperx", tmp / "base.json", bs, PARAMS["ik"])
    _write_masks(tmp / "masks.npz", episode.rendered.arm_mask)
    inpaint_stage.run_inpaint(folder, tmp / "masks.npz", tmp / "inpaint.npz", PARAMS["inpaint"])
    depth_stage.run_depth(folder, tmp / "gripper.parquet", tmp / "masks.npz", tmp / "depth.npz", PARAMS["depth"])
    params = {
        **{k: PARAMS[k] for k in ("ik", "render", "composite")},
        "person_visible": PARAMS["curation"]["person_visible"],
    }
    summary = stage.render_episode(
        folder,
        tmp / "gripper.parquet",
        tmp / "base.json",
        tmp / "masks.npz",
        tmp / "inpaint.npz",
        tmp / "depth.npz",
        "viperx",
        tmp / "out",
        params,
    )
    return episode, tmp, summary


def test_depth_model_refuses_masks_of_another_episode(rendered_episode, monkeypatch):
    """A masks file whose frames or size differ from the video is named, before any frame is scaled."""
    from ego2robot.errors import InputError

    episode, tmp, _ = rendered_episode
    n = episode.meta.num_frames
    _write_masks(tmp / "short_masks.npz", np.zeros((n - 1, 120, 160), bool))
    monkeypatch.setattr(depth_stage, "_depth_model", lambda name, params: lambda frame: np.ones(frame.shape[:2]))
    params = {**PARAMS["depth"], "estimator": "stub", "use_sensor_depth": False}
    with pytest.raises(
        InputError, match=rf"short_masks\.npz: masks \({n - 1}, 120, 160\) do not match the video \({n}, 120, 160\)"
    ):
        depth_stage.run_depth(
            tmp / "episode", tmp / "gripper.parquet", tmp / "short_masks.npz", tmp / "stub_depth.npz", params
        )
    assert not (tmp / "stub_depth.npz").exists()


def test_episode_renders_and_composites(rendered_episode):
    episode, tmp, summary = rendered_episode
    n = episode.meta.num_frames
    assert json.loads((tmp / "base.json").read_text())["arms"]["right"]["fr"] > 0.5
    composite = video.read_frames(tmp / "out/composite.mp4")
    assert composite.shape == (n, 120, 160, 3)
    facts = pq.read_table(tmp / "out/frames.parquet")
    visible = np.asarray(facts["visible_pixels"])
    assert (visible > 0).mean() > 0.9 and summary["visible_frames"] == int((visible > 0).sum())
    error = np.asarray(facts["tracking_error_right_m"])
    assert np.nanmedian(error) < 0.01
    fraction = np.asarray(facts["robot_mask_fraction"])
    assert np.allclose(fraction, np.asarray(facts["robot_pixels"]) / (120 * 160))
    assert (np.asarray(facts["gripper_pixels"]) <= np.asarray(facts["robot_pixels"])).all()
    # The L1 person_visible measure: not taken on synthetic-renderer pixels (NaN; measured on
    # a real video in tests/test_workflow.py's Path B run).
    assert np.isnan(np.asarray(facts["person_fraction"])).all()
    # The table reads back through the curation reader, and an older file without the column still reads.
    assert set(tables.read_render_frames(tmp / "out/frames.parquet")) == set(tables.RENDER_FRAMES_SCHEMA.names)
    pq.write_table(facts.drop_columns(["person_fraction"]), tmp / "old_frames.parquet")
    assert "person_fraction" not in tables.read_render_frames(tmp / "old_frames.parquet")
    joints = np.load(tmp / "out/joints.npz")
    assert joints["qpos"].shape[0] == n and len(joints["joint_names"]) > 0
    # The reached TCP (what export turns into state and action) is the target up to the
    # recorded IK error; no arm follows the left hand of a right-hand episode.
    gripper = tables.gripper_arrays(tables.read_table(tmp / "gripper.parquet", tables.GRIPPER_SCHEMA), "right")
    reached = joints["tcp_world"][:, 1, :3, 3]
    miss = np.linalg.norm(reached - base_stage.world_tcp(gripper)[:, :3, 3], axis=1)
    assert np.allclose(miss, error, equal_nan=True, atol=1e-9)
    assert np.isnan(joints["tcp_world"][:, 0]).all() and np.isnan(joints["gripper_width"][:, 0]).all()
    lo, hi = load_robot("viperx").arms[0].width_range
    assert ((joints["gripper_width"][:, 1] >= lo - 1e-6) & (joints["gripper_width"][:, 1] <= hi + 1e-6)).all()
    # Away from the robot the composite is the inpainted frame (up to the video codec):
    # the person is gone, the clean plate shows through.
    store = visual_io.read_inpainted(tmp / "inpaint.npz")
    source = video.read_frames(tmp / "episode/rgb.mp4")
    t = n // 2
    background = store.apply(t, source[t])
    robotless = np.asarray(facts["robot_pixels"])[t] < 120 * 160
    assert robotless
    diff = np.abs(composite[t].astype(int) - background.astype(int)).max(axis=2)
    assert np.median(diff) < 6
