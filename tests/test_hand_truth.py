"""The protocol that judges Path B against recorded hands (ego2robot.evaluation.hand_truth),
checked on the synthetic source's hands, whose joints are known: every figure comes back as
the perturbation put in."""

from __future__ import annotations

import numpy as np
import pytest

from ego2robot.evaluation import hand_truth
from ego2robot.geometry.camera import project
from tests.conftest import GT_CONFIG
from tests.helpers import generated_episode


@pytest.fixture(scope="module")
def bimanual():
    ep = generated_episode(GT_CONFIG, "bimanual-000")
    return ep, ep.meta.intrinsics, (ep.meta.width, ep.meta.height)


def test_a_perfect_estimate_scores_zero(bimanual):
    ep, K, size = bimanual
    truth = ep.keypoints_cam
    figures = hand_truth.compare_hand(
        "left", truth["left"], np.ones(len(truth["left"]), bool), truth["left"], truth["right"], K, size
    )
    assert figures.in_view > 0.8 * len(truth["left"])
    assert figures.tracked_in_view == 1.0 and figures.swaps == 0
    assert figures.wrist_px < 1e-6 and figures.ray_deg < 1e-3 and figures.wrist_cm < 1e-6
    assert figures.depth_ratio == pytest.approx(1.0) and figures.knuckle_depth_ratio == pytest.approx(1.0)


def test_depth_scale_swaps_and_gaps_come_back_as_put_in(bimanual):
    ep, K, size = bimanual
    left, right = ep.keypoints_cam["left"], ep.keypoints_cam["right"]
    T = len(left)
    seen = hand_truth.in_view(left, K, size)
    # 1.2 × farther along every ray: the same pixels, 20 % more depth
    estimate = left * 1.2
    valid = np.ones(T, bool)
    gaps = np.flatnonzero(seen)[::5]
    valid[gaps] = False
    swapped = np.flatnonzero(seen & valid)[:7]
    estimate[swapped] = right[swapped] * 1.2
    figures = hand_truth.compare_hand("left", estimate, valid, left, right, K, size)
    assert figures.swaps == 7
    assert figures.tracked_in_view == pytest.approx((seen & valid).sum() / seen.sum())
    assert figures.depth_ratio == pytest.approx(1.2) and figures.knuckle_depth_ratio == pytest.approx(1.2)
    assert figures.ray_deg < 1e-3 and figures.wrist_px < 1e-6
    expected_cm = 100 * 0.2 * np.median(np.linalg.norm(left[seen & valid][:, 0], axis=1))
    assert figures.wrist_cm == pytest.approx(expected_cm, rel=0.05)


def test_a_hand_out_of_view_or_behind_the_camera_is_not_counted(bimanual):
    ep, K, size = bimanual
    left = ep.keypoints_cam["left"].copy()
    left[:10, :, 2] = -np.abs(left[:10, :, 2])  # behind the camera
    left[10:20, :, 0] += 10.0  # far to the right, outside the image
    seen = hand_truth.in_view(left, K, size)
    assert not seen[:20].any()


def test_gripper_comparison_uses_the_frames_both_tracks_have():
    rng = np.random.default_rng(0)
    a = rng.normal(0, 0.1, (50, 3)) + [0, 0, 0.5]
    b = a + [0.03, 0.0, 0.04]  # 5 cm off
    width_a, width_b = np.full(50, 0.05), np.full(50, 0.07)
    valid_a, valid_b = np.ones(50, bool), np.ones(50, bool)
    valid_b[:10] = False
    b[:10] = 99.0  # never compared
    tcp_cm, width_cm, n = hand_truth.compare_grippers(a, width_a, valid_a, b, width_b, valid_b)
    assert n == 40 and tcp_cm == pytest.approx(5.0) and width_cm == pytest.approx(2.0)


def test_projection_offsets_measure_shift_and_size(bimanual):
    ep, K, _ = bimanual
    truth = ep.keypoints_cam["right"][:30]
    uv = project(truth, K)
    centre = uv[:, 1:].mean(axis=1, keepdims=True)
    image = centre + 0.8 * (uv - centre) + [4.0, -3.0]  # the picture's hand 0.8 × the size, 5 px off
    bound = hand_truth.projection_offsets(truth, image, K)
    assert bound.frames == 30
    assert bound.scale == pytest.approx(0.8, abs=1e-6)
    assert bound.centroid_px == pytest.approx(5.0, abs=1.5)  # the wrist is not at the fingers' centre


def test_parallax_recovers_a_still_hands_depth_from_the_camera_motion():
    K = np.array([[400.0, 0, 320], [0, 400.0, 240], [0, 0, 1]])
    rng = np.random.default_rng(1)
    hand_world = rng.normal(0, 0.03, (21, 3)) + [0.05, 0.2, 0.45]  # stands still
    T = 30
    T_world_cam = np.tile(np.eye(4), (T, 1, 1))
    T_world_cam[:, 0, 3] = np.linspace(0, 0.06, T)  # the head slides 6 cm sideways
    hand_cam = np.stack([(hand_world - T_world_cam[t, :3, 3]) @ T_world_cam[t, :3, :3] for t in range(T)])
    joints = project(hand_cam, K)
    depths = hand_truth.parallax_depth(joints, np.broadcast_to(hand_world, (T, 21, 3)), T_world_cam, K)
    assert depths
    for t, z in depths:
        assert z == pytest.approx(hand_cam[t, list(hand_truth.KNUCKLES), 2].mean(), rel=1e-6)
    # a hand that moves gives no parallax depth: its own motion would be taken for depth
    moving = np.broadcast_to(hand_world, (T, 21, 3)) + np.linspace(0, 0.1, T)[:, None, None]
    assert hand_truth.parallax_depth(joints, moving, T_world_cam, K) == []
