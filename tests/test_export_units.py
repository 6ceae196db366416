"""Export units: speed subsampling counts, stretches, exported state/action, mixing weights."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ego2robot.action.state_action import state_action
from ego2robot.config import load_params
from ego2robot.errors import ConfigError
from ego2robot.export import manifests, speed
from tests.test_action import integrate_actions

PARAMS = load_params()


@pytest.mark.parametrize("factor", [0.60, 0.45, 0.25, 1.0])
@pytest.mark.parametrize("valid_count", [1, 7, 50, 333])
def test_subsampled_count_is_curated_times_factor_within_one(factor, valid_count):
    mask = np.zeros(500, bool)
    mask[np.random.default_rng(valid_count).choice(500, valid_count, replace=False)] = True
    picks = speed.select_frames(mask, factor, "subsample")
    assert abs(len(picks) - valid_count * factor) <= 1
    assert mask[picks].all() and picks[0] == np.flatnonzero(mask)[0]


def test_subsampling_is_even_in_time():
    picks = speed.select_frames(np.ones(100, bool), 0.6, "subsample")
    assert set(np.diff(picks)) <= {1, 2} and len(picks) == 60
    assert speed.export_fps(15, 0.6) == 9.0 and speed.export_fps(30, 0.25) == 7.5


def test_retime_keeps_every_curated_frame():
    mask = np.r_[np.ones(10, bool), np.zeros(5, bool), np.ones(7, bool)]
    assert len(speed.select_frames(mask, 0.45, "retime")) == 17


def test_stretches_split_at_removed_frames():
    mask = np.r_[np.ones(10, bool), np.zeros(5, bool), np.ones(7, bool)]
    groups = speed.split_at_gaps(speed.select_frames(mask, 0.6, "subsample"), mask)
    assert len(groups) == 2 and groups[0].max() < 10 and groups[1].min() >= 15


def test_runs_closer_than_the_join_gap_are_one_stretch():
    # runs [0, 10), [13, 20) (a gap of 3), [26, 30) (a gap of 6)
    mask = np.r_[np.ones(10, bool), np.zeros(3, bool), np.ones(7, bool), np.zeros(6, bool), np.ones(4, bool)]
    picks = speed.select_frames(mask, 1.0, "subsample")
    assert [len(g) for g in speed.split_at_gaps(picks, mask, 0)] == [10, 7, 4]
    assert [len(g) for g in speed.split_at_gaps(picks, mask, 3)] == [17, 4]
    assert [len(g) for g in speed.split_at_gaps(picks, mask, 6)] == [21]
    joined = speed.split_at_gaps(picks, mask, 3)[0]
    assert mask[joined].all() and joined[9] == 9 and joined[10] == 13  # the step across the gap


def test_the_episode_floor_is_seconds_at_the_exported_rate():
    assert speed.floor_frames(1.7, 9.0) == 16  # 15.3 frames → 16
    assert speed.floor_frames(1.0, 9.0) == 9 and speed.floor_frames(0.0, 9.0) == 1
    with pytest.raises(ConfigError, match="min_episode_s"):
        speed.floor_frames(-1.0, 9.0)


def test_bad_speed_settings_are_config_errors():
    with pytest.raises(ConfigError, match="speed_factor"):
        speed.select_frames(np.ones(3, bool), 1.5, "subsample")
    with pytest.raises(ConfigError, match="speed_mode"):
        speed.select_frames(np.ones(3, bool), 0.5, "faster")


def random_poses(n: int, rng: np.random.Generator) -> np.ndarray:
    T = np.repeat(np.eye(4)[None], n, axis=0)
    T[:, :3, :3] = Rotation.from_rotvec(np.cumsum(rng.normal(0, 0.05, (n, 3)), axis=0)).as_matrix()
    T[:, :3, 3] = np.cumsum(rng.normal(0, 0.01, (n, 3)), axis=0)
    return T


def test_state_is_the_tcp_in_the_camera_and_actions_integrate_back():
    rng = np.random.default_rng(3)
    n = 25
    cams, tcp_right = random_poses(n, rng), random_poses(n, rng)
    tcp = np.full((n, 2, 4, 4), np.nan)
    tcp[:, 1] = tcp_right
    width = np.stack([np.full(n, np.nan), np.linspace(0.02, 0.06, n)], axis=1)
    sa = state_action(tcp, width, cams)
    assert not sa.arm_valid[:, 0].any() and sa.arm_valid[:, 1].all()
    assert np.all(sa.state[:, :7] == 0) and np.all(sa.action[:, :7] == 0)
    T_cam_tcp = np.linalg.inv(cams) @ tcp_right
    assert np.allclose(sa.state[:, 7:10], T_cam_tcp[:, :3, 3])
    assert np.allclose(Rotation.from_rotvec(sa.state[:, 10:13]).as_matrix(), T_cam_tcp[:, :3, :3], atol=1e-9)
    position, rotation = integrate_actions(cams, tcp_right[0, :3, 3], tcp_right[0, :3, :3], sa.action[:, 7:14])
    assert np.allclose(position, tcp_right[:, :3, 3], atol=1e-9) and np.allclose(
        rotation, tcp_right[:, :3, :3], atol=1e-9
    )
    assert np.allclose(sa.action[:-1, 13], width[1:, 1]) and np.allclose(sa.action[-1, 7:13], 0)


def ego_rows():
    return [
        {"name": "synthetic/panda", "hours": 0.01, "frames": 324, "group": "ego2robot", "location": "x"},
        {"name": "synthetic/ur5e", "hours": 0.03, "frames": 972, "group": "ego2robot", "location": "y"},
    ]


@pytest.mark.parametrize("ratio", PARAMS["mix"]["ratios"])
@pytest.mark.parametrize("rule", ["hours", "uniform"])
def test_manifest_weights_sum_to_one_and_follow_the_ratio(ratio, rule):
    mix = {**PARAMS["mix"], "within_group_weighting": rule}
    m = manifests.manifest(ratio, ego_rows(), mix)
    weights = {d["name"]: d["weight"] for d in m["datasets"]}
    assert sum(weights.values()) == pytest.approx(1.0)
    ego = sum(d["weight"] for d in m["datasets"] if d["group"] == "ego2robot")
    assert ego == pytest.approx(ratio["ego2robot"] / (ratio["ego2robot"] + ratio["robot"]))
    if rule == "hours":
        assert weights["synthetic/ur5e"] == pytest.approx(3 * weights["synthetic/panda"])
        assert weights["interndata"] / weights["droid"] == pytest.approx(3650 / 511)
    else:
        assert weights["droid"] == pytest.approx(weights["agibot_world"])
    assert sum(d["expected_frames"] for d in m["datasets"]) == pytest.approx(mix["total_frames"])
    assert m["ratio_met"] and not m["warnings"]


def test_manifest_with_nothing_exported_gives_the_robot_group_everything_and_says_so():
    empty = [{**ego_rows()[0], "hours": 0.0, "frames": 0}]
    for rows in ([], empty):
        m = manifests.manifest(PARAMS["mix"]["ratios"][0], rows, PARAMS["mix"])
        assert not m["ratio_met"] and "holds nothing" in m["warnings"][0]
        assert sum(d["weight"] for d in m["datasets"]) == pytest.approx(1.0)
        assert all(d["weight"] == 0 for d in m["datasets"] if d["group"] == "ego2robot")
    with pytest.raises(ConfigError, match="no data"):
        manifests.manifest(PARAMS["mix"]["ratios"][0], [], {**PARAMS["mix"], "robot_datasets": []})
    with pytest.raises(ConfigError, match="frames"):
        manifests.manifest(
            PARAMS["mix"]["ratios"][0], ego_rows(), {**PARAMS["mix"], "within_group_weighting": "frames"}
        )
