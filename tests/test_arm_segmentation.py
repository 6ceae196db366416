"""The built-in CPU arm segmenter against the synthetic ground-truth person masks."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from ego2robot.errors import ConfigError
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
    masks = segment_arms(
        episode.rendered.rgb, episode.keypoints_cam, valid, np.asarray(episode.meta.K), {**SHIPPED, **overrides}
    )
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
    masks = segment_arms(frames, keypoints, {"right": valid}, K)
    assert not masks[~valid].any()
    assert masks[valid].reshape(valid.sum(), -1).any(axis=1).all()


def test_settings_override_by_name_and_reject_unknown_keys():
    assert resolve_settings(None) == BuiltinSegmenterSettings()
    assert resolve_settings(SHIPPED) == BuiltinSegmenterSettings()  # params.yaml lists the defaults
    assert resolve_settings({"passes": 1, "background_offsets": [5, 10]}).background_offsets == (5, 10)
    with pytest.raises(ConfigError, match=r"masks\.settings\.builtin\.grabcut_iters: unknown setting"):
        resolve_settings({"grabcut_iters": 3})
    with pytest.raises(ConfigError, match=r"masks\.settings\.builtin\.passes"):
        resolve_settings({"passes": 0})
