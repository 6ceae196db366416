"""The built-in CPU arm segmenter against the synthetic ground-truth person masks."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from ego2robot.errors import ConfigError
from ego2robot.geometry.camera import invert_transform, project, transform_points
from ego2robot.sim.motion import SHOULDER
from ego2robot.visual.arm_segmentation import BuiltinSegmenterSettings, resolve_settings, segment_arms
from ego2robot.visual.mask_postprocess import postprocess
from tests.conftest import GT_CONFIG
from tests.helpers import REPO, generated_episode

PARAMS = yaml.safe_load((REPO / "params.yaml").read_text())["masks"]
POSTPROCESS = PARAMS["postprocess"]
SHIPPED = PARAMS["settings"]["builtin"]


def median_iou(masks: np.ndarray, truth: np.ndarray) -> float:
    """Median IoU over the frames whose ground-truth mask is not empty."""
    scores = [(m & g).sum() / (m | g).sum() for m, g in zip(masks, truth) if g.any()]
    return float(np.median(scores))


@pytest.fixture(
    scope="module",
    params=[("right-000", {}), ("bimanual-000", {"max_side_px": 160})],
    ids=["right-shipped", "bimanual-downscaled"],
)
def segmented(request):
    """(episode, raw masks): one hand at the shipped settings, and two hands at a working
    resolution below the frame size (the downscale/upsample path, and faster)."""
    name, overrides = request.param
    episode = generated_episode(GT_CONFIG, name)
    T = episode.meta.num_frames
    valid = {side: np.ones(T, bool) for side in episode.meta.hands}
    # As the masks stage runs it on rendered pixels: without the person prior
    # (person_prior.synthetic_pixels; the masks are bit-identical with it, docs/visual.md).
    settings = {**SHIPPED, **overrides, "person_prior": False}
    masks = segment_arms(episode.rendered.rgb, episode.keypoints_cam, valid, np.asarray(episode.meta.K), settings)
    return episode, masks


def test_masks_have_the_frame_shape(segmented):
    episode, masks = segmented
    assert masks.dtype == bool
    assert masks.shape == episode.rendered.arm_mask.shape


def test_median_iou_after_postprocess(segmented):
    episode, masks = segmented
    assert median_iou(postprocess(masks, POSTPROCESS), episode.rendered.arm_mask) >= 0.85


@pytest.fixture(scope="module")
def clip():
    """20 frames of a one-hand episode: frames, keypoints, K."""
    episode = generated_episode(GT_CONFIG, "right-001")
    return episode.rendered.rgb[:20], {"right": episode.keypoints_cam["right"][:20]}, np.asarray(episode.meta.K)


KEYPOINTS_ONLY = {"person_prior": False, "propagate_frames": 0}  # the per-frame keypoint path alone


@pytest.fixture(scope="module")
def clip_truth():
    """20 frames of a one-hand episode with its ground-truth person masks."""
    episode = generated_episode(GT_CONFIG, "right-001")
    return (episode.rendered.rgb[:20], {"right": episode.keypoints_cam["right"][:20]}, np.asarray(episode.meta.K),
            episode.rendered.arm_mask[:20])  # fmt: skip


@pytest.fixture(scope="module")
def arm_chain():
    """(20, 3, 3) shoulder, elbow, wrist of the synthetic right arm in the camera frame, as
    EgoDex records them (transforms/rightArm, rightForearm, rightHand)."""
    episode = generated_episode(GT_CONFIG, "right-001")
    anim = episode.animation
    world = np.stack([np.broadcast_to(SHOULDER["right"], anim.elbow["right"].shape), anim.elbow["right"],
                      anim.wrist["right"]], axis=1)[:20]  # fmt: skip
    return np.stack([transform_points(invert_transform(anim.T_world_cam[t]), world[t]) for t in range(20)])


def test_no_valid_hand_gives_empty_masks(clip):
    frames, keypoints, K = clip
    masks = segment_arms(frames, keypoints, {"right": np.zeros(len(frames), bool)}, K)
    assert masks.shape == frames.shape[:3] and masks.dtype == bool
    assert not masks.any()
    missing = {"right": np.full_like(keypoints["right"], np.nan)}  # "valid" but no keypoints
    assert not segment_arms(frames, missing, {"right": np.ones(len(frames), bool)}, K).any()


def test_frames_without_a_valid_hand_are_empty(clip):
    frames, keypoints, K = clip
    valid = np.arange(len(frames)) % 2 == 0
    masks = segment_arms(frames, keypoints, {"right": valid}, K, KEYPOINTS_ONLY)
    assert not masks[~valid].any()
    assert masks[valid].reshape(valid.sum(), -1).any(axis=1).all()


def test_propagation_carries_the_arm_into_frames_the_tracker_lost(clip_truth):
    """The hand is tracked in every 5th frame only (a landmarker losing it on real video):
    optical-flow propagation from the tracked frames masks the arm in the others, where the
    keypoint path alone leaves them empty."""
    frames, keypoints, K, truth = clip_truth
    valid = np.arange(len(frames)) % 5 == 0
    lost = ~valid & truth.reshape(len(truth), -1).any(axis=1)
    alone = segment_arms(frames, keypoints, {"right": valid}, K, KEYPOINTS_ONLY)
    carried = segment_arms(frames, keypoints, {"right": valid}, K, {"person_prior": False})
    assert not alone[lost].any()
    assert median_iou(carried[lost], truth[lost]) >= 0.7


def test_recorded_arm_joints_lie_inside_the_mask(clip_truth, arm_chain):
    """Where the source records the arm (EgoDex's shoulder, elbow, wrist), the projected
    upper arm and forearm lie inside the person mask for ≥ 95 % of their in-image length."""
    frames, keypoints, K, _ = clip_truth
    valid = {"right": np.ones(len(frames), bool)}
    masks = segment_arms(frames, keypoints, valid, K, {"person_prior": False}, {"right": arm_chain})
    inside, total = 0, 0
    for t in range(len(frames)):
        uv = project(arm_chain[t], K)
        for a, b in zip(uv[:-1], uv[1:]):
            points = np.round(a + np.linspace(0, 1, 200)[:, None] * (b - a)).astype(int)
            seen = (points[:, 0] >= 0) & (points[:, 0] < masks.shape[2]) & (points[:, 1] >= 0) & (points[:, 1] < masks.shape[1])
            total += seen.sum()
            inside += masks[t, points[seen, 1], points[seen, 0]].sum()
    assert total > 0 and inside / total >= 0.95


def test_settings_override_by_name_and_reject_unknown_keys():
    assert resolve_settings(None) == BuiltinSegmenterSettings()
    assert resolve_settings(SHIPPED) == BuiltinSegmenterSettings()  # params.yaml lists the defaults
    assert resolve_settings({"passes": 1, "background_offsets": [5, 10]}).background_offsets == (5, 10)
    with pytest.raises(ConfigError, match=r"masks\.settings\.builtin\.grabcut_iters: unknown setting"):
        resolve_settings({"grabcut_iters": 3})
    with pytest.raises(ConfigError, match=r"masks\.settings\.builtin\.passes"):
        resolve_settings({"passes": 0})
