"""Camera motion from the background of the synthetic head camera (Path B, no extrinsics)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ego2robot.geometry.camera import invert_transform
from ego2robot.geometry.ego_motion import estimate_camera_motion
from tests.conftest import GT_CONFIG
from tests.helpers import generated_episode


def test_rotations_come_back_within_a_degree_and_static_is_identity():
    ep = generated_episode(GT_CONFIG, "right-000")
    truth = np.array([invert_transform(ep.animation.T_world_cam[0]) @ T for T in ep.animation.T_world_cam])
    estimate = estimate_camera_motion(
        ep.rendered.rgb, ep.rendered.arm_mask, ep.meta.intrinsics, ep.keypoints_cam["right"][:, 0]
    )
    error = [np.degrees(Rotation.from_matrix(a[:3, :3].T @ b[:3, :3]).magnitude()) for a, b in zip(truth, estimate)]
    turned = np.degrees(Rotation.from_matrix(truth[:, :3, :3]).magnitude()).max()
    assert turned > 3.0  # the head did turn
    assert np.median(error) < 1.0 and np.max(error) < 2.0
    # translation: closer than assuming none (the head drifts ~2 cm; see the module's limits)
    moved = np.linalg.norm(truth[:, :3, 3], axis=1)
    off = np.linalg.norm(truth[:, :3, 3] - estimate[:, :3, 3], axis=1)
    assert np.median(off) < np.median(moved)
    static = estimate_camera_motion(ep.rendered.rgb, ep.rendered.arm_mask, ep.meta.intrinsics, static=True)
    assert np.array_equal(static, np.tile(np.eye(4), (len(static), 1, 1)))
