"""Base pose search: keyframes, the paper's grid and pruning, the reach map, exhaustive vs fast."""

from __future__ import annotations

import numpy as np
import pytest

from ego2robot import config
from ego2robot.base_search import grid, keyframes, search, stage
from ego2robot.base_search import reach_map as rm
from ego2robot.geometry.camera import invert_transform, look_at_rotation
from ego2robot.robots import ik
from ego2robot.robots.registry import load_robot
from tests.shipped_settings import shipped_settings

PARAMS = config.load_params()
BS = grid.BaseSearchSettings.from_params(PARAMS["base_search"])


def _camera(target: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = target + np.array([-0.5, 0.0, 0.5])
    T[:3, :3] = look_at_rotation(target - T[:3, 3])
    return T


def _trajectory_from_base(robot, T_world_base: np.ndarray, frames: int = 60, seed: int = 0) -> np.ndarray:
    """TCP poses of the robot standing at ``T_world_base`` moving smoothly near home."""
    rng = np.random.default_rng(seed)
    arm = robot.arms[0]
    amplitude = rng.uniform(0.1, 0.3, len(arm.qpos))
    t = np.linspace(0, 2 * np.pi, frames)
    out = np.empty((frames, 4, 4))
    for k in range(frames):
        q = robot.home_qpos()
        q[arm.qpos] = np.clip(arm.home + amplitude * np.sin(t[k] + np.arange(len(arm.qpos))), arm.lower, arm.upper)
        out[k] = T_world_base @ ik.forward_tcp(robot, q)[0]
    return out


def test_keyframes_cover_the_extremes():
    rng = np.random.default_rng(0)
    positions = np.cumsum(rng.normal(0, 0.01, (200, 3)), axis=0)
    rotations = np.tile(np.eye(3), (200, 1, 1))
    valid = np.ones(200, bool)
    valid[50:60] = False
    chosen = keyframes.select_keyframes(positions, rotations, valid, 20)
    assert len(chosen) == 20 and valid[chosen].all() and (np.diff(chosen) > 0).all()
    frames = np.flatnonzero(valid)
    for axis in range(3):
        assert frames[np.argmin(positions[frames, axis])] in chosen
        assert frames[np.argmax(positions[frames, axis])] in chosen
    assert len(keyframes.select_keyframes(positions[:7], rotations[:7], valid[:7], 20)) == 7


def test_grid_counts_and_documented_pruning():
    camera = _camera(np.array([0.5, 0.0, 0.8]))
    trajectory = np.array([[0.5, 0.0, 0.8], [0.55, 0.05, 0.85]])
    reach = 1.272
    c = grid.candidate_bases(BS, reach, "right", camera, trajectory)
    assert c.generated == 7 * 7 * 5 * 45
    assert c.count + c.pruned_camera + c.pruned_reach == c.generated
    base = c.T_world_base[:, :3, 3]
    assert (np.linalg.norm(base - camera[:3, 3], axis=1) >= 0.20).all()
    distances = np.linalg.norm(trajectory[None] - base[:, None], axis=2)
    assert (distances.max(axis=1) <= 0.9 * reach).all() and (distances.min(axis=1) >= 0.08).all()
    # the positions that were pruned break one of the rules
    positions = grid.positions(BS, reach, "right") @ camera[:3, :3].T + camera[:3, 3]
    kept = set(c.position_index.tolist())
    for index, p in enumerate(positions):
        d = np.linalg.norm(trajectory - p, axis=1)
        breaks = np.linalg.norm(p - camera[:3, 3]) < 0.2 or d.max() > 0.9 * reach or d.min() < 0.08
        assert (index not in kept) == breaks
    # lateral offsets flip sign with the arm; orientations are proper rotations
    left = grid.positions(BS, reach, "left")
    np.testing.assert_allclose(left[:, 0], -grid.positions(BS, reach, "right")[:, 0])
    R = grid.orientations(BS)
    assert len(R) == 45
    np.testing.assert_allclose(np.einsum("nji,njk->nik", R, R), np.tile(np.eye(3), (45, 1, 1)), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0)


def test_upright_base_points_up_for_a_downward_camera():
    R = grid.upright_rotation(np.pi / 2)  # camera looking straight down
    np.testing.assert_allclose(R[:, 2], [0, 0, -1], atol=1e-12)  # base up = towards the camera


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@pytest.fixture(scope="module")
def panda_map(panda):
    cfg = BS.reach_map
    return rm.build_reach_map(panda, cfg.voxel_size_m, cfg.orientation_bins, cfg.roll_bins, cfg.joint_samples, 0)


def test_reach_map_marks_what_fk_reaches(panda, panda_map, tmp_path):
    rng = np.random.default_rng(3)
    arm = panda.arms[0]
    poses = []
    for _ in range(200):
        q = panda.home_qpos()
        q[arm.qpos] = rng.uniform(arm.lower, arm.upper)
        poses.append(ik.forward_tcp(panda, q)[0])
    poses = np.array(poses)
    hits = panda_map.lookup(0, poses[:, :3, 3], poses[:, :3, 0], poses[:, :3, 2])
    assert hits.mean() > 0.8  # sampled and dilated: what FK reaches is mostly marked
    far = panda_map.lookup(0, np.array([[3.0, 0, 0]]), np.array([[1.0, 0, 0]]), np.array([[0, 0, 1.0]]))
    assert not far.any()
    rm.save_reach_map(panda_map, tmp_path / "m.npz")
    again = rm.load_reach_map(tmp_path / "m.npz")
    np.testing.assert_array_equal(again.occupancy, panda_map.occupancy)


SMALL_GRID = shipped_settings(
    grid.BaseSearchSettings,
    lateral_reach_fractions=[0.3, 0.5],
    forward_reach_fractions=[0.3, 0.5],
    vertical_reach_fractions=[0.0, -0.2],
    pitch_deg=[45],
    yaw_deg=[0, 20],
    roll_deg=[0],
)


def test_dilation_is_scipys_binary_dilation_by_the_3x3x3_box():
    from scipy.ndimage import binary_dilation

    rng = np.random.default_rng(0)
    box = np.ones((3, 3, 3, 1), bool)
    for shape, density in (((7, 5, 6, 4), 0.05), ((1, 9, 2, 3), 0.2), ((10, 10, 10, 2), 0.001)):
        grid_ = rng.uniform(size=shape) < density
        assert np.array_equal(rm.dilate_voxels(grid_), binary_dilation(grid_, structure=box))
    corner = np.zeros((4, 4, 4, 1), bool)
    corner[0, 0, 0] = True  # nothing wraps round to the far side
    assert rm.dilate_voxels(corner)[:2, :2, :2].all() and rm.dilate_voxels(corner).sum() == 8


def test_exhaustive_finds_a_fully_feasible_base_and_fast_matches_it(panda, panda_map):
    camera = np.eye(4)
    camera[:3, 3] = [0.0, 0.0, 1.4]
    camera[:3, :3] = look_at_rotation(np.array([1.0, 0.0, -1.0]))
    # the robot really stands at one of the small grid's candidates
    T_cam_base = np.eye(4)
    T_cam_base[:3, 3] = grid.positions(SMALL_GRID, panda.facts["reach_m"], "right")[3]
    T_cam_base[:3, :3] = grid.orientations(SMALL_GRID)[0]
    true_base = camera @ T_cam_base
    trajectory = _trajectory_from_base(panda, true_base)
    exhaustive = stage.search_bases(
        panda, {"right": trajectory}, np.repeat(camera[None], 60, 0), SMALL_GRID, PARAMS["ik"], None, "exhaustive"
    )
    fast = stage.search_bases(
        panda, {"right": trajectory}, np.repeat(camera[None], 60, 0), SMALL_GRID, PARAMS["ik"], panda_map, "fast"
    )
    assert exhaustive["arms"]["right"]["fr"] == 1.0
    assert exhaustive["candidates"]["generated"] == 8 * 2
    assert exhaustive["arms"]["right"]["score"] - fast["arms"]["right"]["score"] <= 0.02
    assert fast["candidates"]["scored"] <= exhaustive["candidates"]["scored"]
    # the chosen base really reaches every keyframe
    T_base = np.array(exhaustive["arms"]["right"]["T_world_base"])
    solver = search.KeyframeIK(panda, 0, SMALL_GRID, PARAMS["ik"])
    kf = exhaustive["keyframes"]["right"]
    assert all(solver.solve(invert_transform(T_base) @ trajectory[k])[0] for k in kf)


def test_unreachable_episode_is_a_recorded_result_not_a_crash(panda, panda_map):
    camera = np.eye(4)
    camera[:3, :3] = look_at_rotation(np.array([1.0, 0.0, -1.0]))
    far = np.tile(np.eye(4), (30, 1, 1))
    far[:, :3, 3] = np.linspace([0.0, -5.0, 0.0], [0.0, 5.0, 0.0], 30)  # 10 m long: no base reaches it
    result = stage.search_bases(panda, {"right": far}, np.repeat(camera[None], 30, 0), BS, PARAMS["ik"], panda_map)
    assert result["feasible"] is False and result["arms"]["right"]["feasible"] is False


def test_two_instances_see_each_other(panda):
    a, b = np.eye(4), np.eye(4)
    b[:3, 3] = [0.0, 0.05, 0.0]  # two bases 5 cm apart collide
    model = search.two_instance_model(panda, a, b)
    q = panda.home_qpos()
    assert search.cross_contacts(model, panda.model.nq, q, q) > 0
    b[:3, 3] = [0.0, 2.0, 0.0]
    assert search.cross_contacts(search.two_instance_model(panda, a, b), panda.model.nq, q, q) == 0
