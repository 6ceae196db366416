"""Action alignment: Eq. 1–3, the velocity filter, smoothing, gaps, blends, App. C actions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from ego2robot import config
from ego2robot.action import camera_actions, filters, gaps, retarget
from ego2robot.action.trajectory import align_hand, keypoints_to_world
from ego2robot.sim import human_hand
from tests.shipped_settings import shipped_grasp

GRASP = shipped_grasp()  # the action section of the shipped params.yaml

ACTION = config.load_params()["action"]


def integrate_actions(
    T_world_cam: np.ndarray, position0: np.ndarray, rotation0: np.ndarray, actions: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`~ego2robot.action.camera_actions.relative_eef_actions`: world poses
    from the first pose and the actions (the tests integrate actions back to the poses with it)."""
    n = len(actions)
    position = np.empty((n, 3))
    rotation = np.empty((n, 3, 3))
    position[0], rotation[0] = position0, rotation0
    for t in range(n - 1):
        R_wc = T_world_cam[t, :3, :3]
        position[t + 1] = position[t] + R_wc @ actions[t, :3]
        dR_world = R_wc @ Rotation.from_rotvec(actions[t, 3:6]).as_matrix() @ R_wc.T
        rotation[t + 1] = dR_world @ rotation[t]
    return position, rotation


def _hand(thumb, index, middle, wrist) -> np.ndarray:
    kp = np.zeros((1, 21, 3))
    kp[0, 4], kp[0, 8], kp[0, 12], kp[0, 0] = thumb, index, middle, wrist
    return kp


@pytest.mark.parametrize("side, s", [("right", 1.0), ("left", -1.0)])
def test_eq_1_to_3_by_hand(side, s):
    thumb, index, middle, wrist = [0.02, 0.05, 0.01], [0.03, -0.01, 0.0], [0.04, -0.02, -0.01], [-0.06, 0.0, 0.0]
    g = retarget.grasp_frames(_hand(thumb, index, middle, wrist), side, **GRASP)
    vf = np.array([0.7 * 0.03 + 0.3 * 0.04, 0.7 * -0.01 + 0.3 * -0.02, 0.3 * -0.01])
    tcp = (np.array(thumb) + vf) / 2
    w = np.sqrt(((np.array(thumb) - vf) ** 2).sum())
    z = s * (np.array(thumb) - vf) / w
    d = vf - np.array(wrist)
    y = np.cross(z, d) / np.linalg.norm(np.cross(z, d))
    x = np.cross(y, z)
    np.testing.assert_allclose(g.position[0], tcp, atol=1e-9)
    np.testing.assert_allclose(g.width[0], w, atol=1e-9)
    np.testing.assert_allclose(g.rotation[0], np.stack([x, y, z], axis=1), atol=1e-9)
    assert not g.frozen[0]


def test_handedness_flips_jaw_axis_and_normal():
    kp = _hand([0.02, 0.05, 0.01], [0.03, -0.01, 0.0], [0.04, -0.02, -0.01], [-0.06, 0.0, 0.0])
    right = retarget.grasp_frames(kp, "right", **GRASP).rotation[0]
    left = retarget.grasp_frames(kp, "left", **GRASP).rotation[0]
    np.testing.assert_allclose(left[:, 2], -right[:, 2], atol=1e-12)
    np.testing.assert_allclose(left[:, 1], -right[:, 1], atol=1e-12)
    np.testing.assert_allclose(left[:, 0], right[:, 0], atol=1e-12)  # approach is the same


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, (4, 3), elements=st.floats(-0.3, 0.3)), st.sampled_from(["left", "right"]))
def test_rotation_is_proper_orthonormal(points, side):
    g = retarget.grasp_frames(_hand(*points), side, **GRASP)
    if not g.frozen[0]:
        R = g.rotation[0]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
        assert abs(np.linalg.det(R) - 1) < 1e-9


def test_freeze_fires_exactly_in_degenerate_cases():
    good = _hand([0.02, 0.05, 0.0], [0.03, -0.01, 0.0], [0.03, -0.01, 0.0], [-0.06, 0.0, 0.0])[0]
    narrow = good.copy()
    narrow[4] = narrow[8] + [0.0, 0.0099, 0.0]  # w = 0.0099 < 0.01
    barely = good.copy()
    barely[4] = barely[8] + [0.0, 0.0101, 0.0]  # w = 0.0101 ≥ 0.01
    collinear = good.copy()
    collinear[0] = collinear[8] - 2 * (collinear[4] - collinear[8])  # d ∥ z: z × d = 0
    g = retarget.grasp_frames(np.stack([good, narrow, barely, collinear, good]), "right", **GRASP)
    np.testing.assert_array_equal(g.frozen, [False, True, False, True, False])
    np.testing.assert_allclose(g.rotation[1], g.rotation[0])  # frozen to the last valid
    np.testing.assert_allclose(g.rotation[3], g.rotation[2])


def test_hemisphere_alignment():
    q = np.array([[1, 0, 0, 0], [-0.99, -0.1, 0, 0], [0.98, 0.2, 0, 0]], float)
    aligned = filters.hemisphere_align(q)
    assert (np.sum(aligned[1:] * aligned[:-1], axis=1) > 0).all()


def _synthetic_hand(n=200, fps=30.0):
    """A smooth reach-and-pinch keypoint sequence in the world frame (right hand)."""
    t = np.arange(n) / fps
    keypoints = np.empty((n, 21, 3))
    for i, time in enumerate(t):
        closure = 0.5 + 0.4 * np.sin(0.8 * time)
        R = Rotation.from_euler("xyz", [0.3 * np.sin(0.5 * time), 0.5, 0.2 * time]).as_matrix()
        p = np.array([0.4 + 0.1 * np.sin(time), 0.1 * np.cos(0.7 * time), 0.8 + 0.05 * time])
        keypoints[i] = p + human_hand.hand_keypoints(closure, "right") @ R.T
    return keypoints


def _truth(keypoints):
    g = retarget.grasp_frames(keypoints, "right", **GRASP)
    return g.position, g.width


def test_smoothing_tracks_ground_truth_under_noise():
    fps = 30.0
    kp = _synthetic_hand(fps=fps)
    cam = np.tile(np.eye(4), (len(kp), 1, 1))
    noisy = kp + np.random.default_rng(0).normal(0, 0.003, kp.shape)
    tr = align_hand(noisy, np.ones(len(kp), bool), cam, "right", fps, ACTION)
    tcp, width = _truth(kp)
    assert np.median(np.linalg.norm(tr.position - tcp, axis=1)) < 0.01
    assert np.median(np.abs(tr.width - width)) < 0.005


def test_velocity_filter_removes_injected_jumps():
    fps = 30.0
    kp = _synthetic_hand(fps=fps)
    rng = np.random.default_rng(1)
    jumps = rng.choice(np.arange(1, len(kp) - 1), size=len(kp) // 10, replace=False)
    corrupted = kp.copy()
    directions = rng.normal(size=(len(jumps), 3))
    corrupted[jumps] += (0.10 * directions / np.linalg.norm(directions, axis=1, keepdims=True))[:, None, :]
    cam = np.tile(np.eye(4), (len(kp), 1, 1))
    tr = align_hand(corrupted, np.ones(len(kp), bool), cam, "right", fps, ACTION)
    tcp, _ = _truth(kp)
    error = np.linalg.norm(tr.position - tcp, axis=1)
    assert tr.filtered[jumps].all()
    assert np.median(error) < 0.01 and error.max() < 0.03
    unfiltered = align_hand(
        corrupted,
        np.ones(len(kp), bool),
        cam,
        "right",
        fps,
        {**ACTION, "velocity_filter": {**ACTION["velocity_filter"], "rounds": 0}},
    )
    # without the filter the jumps survive smoothing
    assert np.linalg.norm(unfiltered.position - tcp, axis=1).max() > 2 * error.max()


def test_world_frame_round_trip_with_moving_camera():
    kp_world = _synthetic_hand(n=40)
    T = np.tile(np.eye(4), (40, 1, 1))
    T[:, :3, :3] = Rotation.from_euler("z", np.linspace(0, 0.5, 40)[:, None]).as_matrix()
    T[:, :3, 3] = np.linspace([0, 0, 1.2], [0.1, 0.05, 1.25], 40)
    kp_cam = np.einsum("tji,tkj->tki", T[:, :3, :3], kp_world - T[:, None, :3, 3])
    np.testing.assert_allclose(keypoints_to_world(kp_cam, T), kp_world, atol=1e-12)
    tr = align_hand(kp_cam, np.ones(40, bool), T, "right", 30.0, ACTION)
    expected_cam = np.einsum("tji,tj->ti", T[:, :3, :3], tr.position - T[:, :3, 3])
    np.testing.assert_allclose(tr.position_cam, expected_cam, atol=1e-12)


def test_gap_classification_and_small_gap_fill():
    detected = np.ones(60, bool)
    detected[:3] = False  # leading: large (nothing before it)
    detected[10:20] = False  # 10 frames: small
    detected[30:41] = False  # 11 frames: large
    detected[58:] = False  # trailing: large
    labels = gaps.classify_gaps(detected, 10)
    assert set(labels[10:20]) == {"small"} and set(labels[30:41]) == {"large"}
    assert set(labels[:3]) == {"large"} and set(labels[58:]) == {"large"}
    kp = _synthetic_hand(n=60)
    tr = align_hand(kp, detected, np.tile(np.eye(4), (60, 1, 1)), "right", 30.0, ACTION)
    assert tr.valid[10:20].all() and not tr.valid[30:41].any()
    assert np.isfinite(tr.position[10:20]).all() and np.isnan(tr.position[30:41]).all()
    tcp, _ = _truth(kp)
    assert np.linalg.norm(tr.position[10:20] - tcp[10:20], axis=1).max() < 0.02


def test_blend_length_at_clamps_and_between():
    hb = dict(
        min_frames=5,
        max_frames=90,
        position_weight=0.6,
        rotation_weight=0.4,
        position_step_m=0.00325,
        rotation_step_deg=1.08,
    )
    assert gaps.home_blend_frames(0.0, 0.0, **hb) == 5
    assert gaps.home_blend_frames(0.01, 0.0, **hb) == 5  # ⌈0.6 · 3.08⌉ = 2 → clamp 5
    assert gaps.home_blend_frames(5.0, np.pi, **hb) == 90
    # 0.6 · 100/3.25 + 0.4 · 20/1.08 = 18.4615 + 7.4074 = 25.87 → 26
    assert gaps.home_blend_frames(0.1, np.deg2rad(20.0), **hb) == 26
    # exactly 90 before the clamp: 0.6 · n_pos = 90 → Δp = 150 · 3.25 mm
    assert gaps.home_blend_frames(0.4875, 0.0, **hb) == 90


def test_blend_gaps_to_home_keeps_tracked_frames():
    T, D = 40, 2
    q = np.tile(np.linspace(0, 1, T)[:, None], (1, D))
    large = np.zeros(T, bool)
    large[10:30] = True
    out = gaps.blend_gaps_to_home(q, large, home=np.array([5.0, -5.0]), blend_frames=[(5, 5)])
    np.testing.assert_array_equal(out[~large], q[~large])
    np.testing.assert_allclose(out[15:25], [[5.0, -5.0]] * 10)
    assert np.all(np.abs(np.diff(out[9:16, 0])) < 5.0 / 2)  # eased, not a jump
    short = np.zeros(T, bool)
    short[5:9] = True
    out = gaps.blend_gaps_to_home(q, short, np.zeros(D), [(10, 10)])
    assert np.isfinite(out).all() and np.array_equal(out[~short], q[~short])


def test_camera_frame_actions_follow_app_c():
    rng = np.random.default_rng(3)
    n = 30
    T_wc = np.tile(np.eye(4), (n, 1, 1))
    T_wc[:, :3, :3] = Rotation.from_rotvec(rng.normal(0, 0.3, (n, 3))).as_matrix()
    T_wc[:, :3, 3] = rng.normal(0, 0.1, (n, 3))
    p = np.cumsum(rng.normal(0, 0.01, (n, 3)), axis=0)
    R = Rotation.from_rotvec(np.cumsum(rng.normal(0, 0.05, (n, 3)), axis=0)).as_matrix()
    g = rng.uniform(0, 0.08, n)
    a = camera_actions.relative_eef_actions(T_wc, p, R, g)
    for t in range(n - 1):  # the App. C formulas, written out for one step
        T_we = np.eye(4)
        T_we[:3, :3], T_we[:3, 3] = R[t], p[t]
        R_ce = (np.linalg.inv(T_wc[t]) @ T_we)[:3, :3]
        dp_ee = R[t].T @ (p[t + 1] - p[t])
        dR_ee = R[t].T @ R[t + 1]
        np.testing.assert_allclose(a[t, :3], R_ce @ dp_ee, atol=1e-12)
        np.testing.assert_allclose(Rotation.from_rotvec(a[t, 3:6]).as_matrix(), R_ce @ dR_ee @ R_ce.T, atol=1e-9)
        assert a[t, 6] == g[t + 1]
    p2, R2 = integrate_actions(T_wc, p[0], R[0], a)
    np.testing.assert_allclose(p2, p, atol=1e-9)
    np.testing.assert_allclose(R2, R, atol=1e-9)


def test_action_stage_on_synthetic_episode_matches_ground_truth(synthetic_episode, tmp_path):
    from ego2robot.action import stage
    from ego2robot.io import tables
    from ego2robot.sources import synthetic

    synthetic.write_episode(synthetic_episode, tmp_path / "ep")
    out = tmp_path / "gripper.parquet"
    stage.run(tmp_path / "ep", out, ACTION)
    table = tables.read_table(out, tables.GRIPPER_SCHEMA)
    for side in synthetic_episode.meta.hands:
        arrays = tables.gripper_arrays(table, side)
        truth = retarget.grasp_frames(synthetic_episode.animation.keypoints_world(side), side, **GRASP)
        assert arrays["valid"].all()
        assert np.median(np.linalg.norm(arrays["position"] - truth.position, axis=1)) < 0.01
        assert np.median(np.abs(arrays["width"] - truth.width)) < 0.005
        # camera-frame copy agrees with the world pose through T_world_cam
        T = synthetic_episode.animation.T_world_cam
        back = np.einsum("tij,tj->ti", T[:, :3, :3], arrays["position_cam"]) + T[:, :3, 3]
        np.testing.assert_allclose(back, arrays["position"], atol=1e-9)
