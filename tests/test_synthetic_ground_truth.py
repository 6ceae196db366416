"""The synthetic source's ground truth is self-consistent (masks, clean plate, depth, keypoints)."""

from __future__ import annotations

import numpy as np

from ego2robot.geometry.camera import project
from ego2robot.sim import human_hand
from ego2robot.sources import synthetic
from tests.conftest import GT_CONFIG


def _pixels(episode, side):
    uv = project(episode.keypoints_cam[side], episode.meta.intrinsics)
    ij = np.round(uv).astype(int)
    H, W = episode.meta.height, episode.meta.width
    inside = (ij[..., 0] >= 0) & (ij[..., 0] < W) & (ij[..., 1] >= 0) & (ij[..., 1] < H)
    return ij, inside


def test_visible_keypoints_project_inside_arm_mask(synthetic_episode):
    ep = synthetic_episode
    hits = total = 0
    for side in ep.keypoints_cam:
        ij, inside = _pixels(ep, side)
        t, k = np.nonzero(inside)
        hits += ep.rendered.arm_mask[t, ij[t, k, 1], ij[t, k, 0]].sum()
        total += len(t)
    assert total > 0.8 * len(ep.keypoints_cam) * 21 * ep.meta.num_frames, "hands should mostly be in view"
    assert hits / total >= 0.95


def test_clean_plate_equals_frame_outside_arm_mask(synthetic_episode):
    r = synthetic_episode.rendered
    outside = ~r.arm_mask
    difference = np.abs(r.rgb.astype(np.int16) - r.clean_plate.astype(np.int16))[outside]
    assert difference.mean() < 1 / 255
    # and the person is really there: inside the mask the frames differ
    assert np.abs(r.rgb.astype(np.int16) - r.clean_plate.astype(np.int16))[r.arm_mask].mean() > 10


def test_depth_at_projected_wrist_equals_keypoint_z(synthetic_episode):
    ep = synthetic_episode
    checked = 0
    for side in ep.keypoints_cam:
        ij, inside = _pixels(ep, side)
        for t in np.flatnonzero(inside[:, 0]):
            u, v = ij[t, 0]
            assert ep.rendered.arm_mask[t, v, u]
            assert abs(ep.rendered.depth[t, v, u] - ep.keypoints_cam[side][t, 0, 2]) < 0.005
            checked += 1
    assert checked >= 0.9 * ep.meta.num_frames * len(ep.keypoints_cam)


def test_keypoints_follow_the_hand_model(synthetic_episode):
    """Bone lengths are those of the hand model in every frame (rigid, metric keypoints)."""
    ep = synthetic_episode
    for side, kp in ep.keypoints_cam.items():
        model = human_hand.hand_keypoints(0.0, side)
        for parent, child in human_hand.BONES:
            lengths = np.linalg.norm(kp[:, child] - kp[:, parent], axis=-1)
            np.testing.assert_allclose(lengths, np.linalg.norm(model[child] - model[parent]), atol=1e-9)


def test_grasp_closes_and_object_moves(synthetic_episode):
    """The scripted pinch closes to the object's width and the grasped object is carried."""
    ep = synthetic_episode
    for task in ep.plan.tasks:
        kp = ep.keypoints_cam[task.side]
        widths = np.array([human_hand.pinch_width(k) for k in kp])
        assert widths.max() > 0.09 and widths.min() < 0.075
        path = ep.animation.object_poses[task.obj][:, :3, 3]
        assert np.linalg.norm(path[-1] - path[0]) > 0.05
        assert path[:, 2].max() - path[0, 2] > 0.05  # lifted


def test_deterministic_by_seed():
    cfg = {**GT_CONFIG, "duration_s": 0.5}
    a = synthetic.generate(cfg, "synthetic", "right-000")
    b = synthetic.generate(cfg, "synthetic", "right-000")
    c = synthetic.generate({**cfg, "seed": 1}, "synthetic", "right-000")
    np.testing.assert_array_equal(a.rendered.rgb, b.rendered.rgb)
    np.testing.assert_array_equal(a.keypoints_cam["right"], b.keypoints_cam["right"])
    assert not np.array_equal(a.keypoints_cam["right"], c.keypoints_cam["right"])


def test_episode_kinds_and_instructions():
    assert synthetic.list_episodes({"episodes": {"right": 2, "left": 1, "bimanual": 1}}) == [
        "right-000",
        "right-001",
        "left-000",
        "bimanual-000",
    ]
    cfg = {**GT_CONFIG, "duration_s": 0.2}
    bimanual = synthetic.generate(cfg, "synthetic", "bimanual-000")
    assert bimanual.meta.hands == ["left", "right"]
    assert "left hand" in bimanual.meta.instruction and "right hand" in bimanual.meta.instruction
    left = synthetic.generate(cfg, "synthetic", "left-000")
    assert left.meta.hands == ["left"] and left.meta.instruction.startswith("pick up the ")
