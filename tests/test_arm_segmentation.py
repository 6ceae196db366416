"""The built-in CPU arm segmenter against the synthetic ground-truth person masks."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from ego2robot.errors import ConfigError
from ego2robot.geometry.camera import invert_transform, project, transform_points
from ego2robot.io.visual import pack, unpack
from ego2robot.sim.motion import SHOULDER
from ego2robot.visual.masks.postprocess import postprocess_packed
from ego2robot.visual.masks.prior import attached_prior
from ego2robot.visual.masks.segmenter import segment_arms
from ego2robot.visual.masks.settings import BuiltinSegmenterSettings
from ego2robot.visual.masks.skeleton import ARM_NEAR_PLANE_M, clip_to_near_plane, draw_arms
from tests.conftest import GT_CONFIG
from tests.helpers import REPO, generated_episode
from tests.shipped_settings import shipped_settings

PARAMS = yaml.safe_load((REPO / "params.yaml").read_text())["masks"]
POSTPROCESS = PARAMS["postprocess"]
SHIPPED = PARAMS["settings"]["builtin"]


def builtin(**overrides) -> BuiltinSegmenterSettings:
    """The shipped built-in segmenter's settings with ``overrides``."""
    return shipped_settings(BuiltinSegmenterSettings, **overrides)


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
    settings = builtin(**overrides, person_prior=False)
    masks = segment_arms(episode.rendered.rgb, episode.keypoints_cam, valid, np.asarray(episode.meta.K), settings)
    return episode, masks


def test_masks_have_the_frame_shape(segmented):
    episode, masks = segmented
    assert masks.dtype == bool
    assert masks.shape == episode.rendered.arm_mask.shape


def test_median_iou_after_postprocess(segmented):
    episode, masks = segmented
    width = masks.shape[2]
    processed = unpack(postprocess_packed(pack(masks), width, POSTPROCESS), width)
    assert median_iou(processed, episode.rendered.arm_mask) >= 0.85


@pytest.fixture(scope="module")
def clip():
    """20 frames of a one-hand episode: frames, keypoints, K."""
    episode = generated_episode(GT_CONFIG, "right-001")
    return episode.rendered.rgb[:20], {"right": episode.keypoints_cam["right"][:20]}, np.asarray(episode.meta.K)


KEYPOINTS_ONLY = builtin(person_prior=False, propagate_frames=0)  # the per-frame keypoint path alone


@pytest.fixture(scope="module")
def clip_truth():
    """20 frames of a one-hand episode with its ground-truth person masks."""
    episode = generated_episode(GT_CONFIG, "right-001")
    return (
        episode.rendered.rgb[:20],
        {"right": episode.keypoints_cam["right"][:20]},
        np.asarray(episode.meta.K),
        episode.rendered.arm_mask[:20],
    )


@pytest.fixture(scope="module")
def arm_chain():
    """(20, 3, 3) shoulder, elbow, wrist of the synthetic right arm in the camera frame, as
    EgoDex records them (transforms/rightArm, rightForearm, rightHand)."""
    episode = generated_episode(GT_CONFIG, "right-001")
    anim = episode.animation
    world = np.stack(
        [np.broadcast_to(SHOULDER["right"], anim.elbow["right"].shape), anim.elbow["right"], anim.wrist["right"]],
        axis=1,
    )[:20]
    return np.stack([transform_points(invert_transform(anim.T_world_cam[t]), world[t]) for t in range(20)])


def test_no_valid_hand_gives_empty_masks(clip):
    frames, keypoints, K = clip
    masks = segment_arms(frames, keypoints, {"right": np.zeros(len(frames), bool)}, K, builtin())
    assert masks.shape == frames.shape[:3] and masks.dtype == bool
    assert not masks.any()
    missing = {"right": np.full_like(keypoints["right"], np.nan)}  # "valid" but no keypoints
    assert not segment_arms(frames, missing, {"right": np.ones(len(frames), bool)}, K, builtin()).any()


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
    carried = segment_arms(frames, keypoints, {"right": valid}, K, builtin(person_prior=False))
    assert not alone[lost].any()
    assert median_iou(carried[lost], truth[lost]) >= 0.7


@pytest.fixture(scope="module")
def two_hands():
    """20 frames of a bimanual episode with its ground-truth person masks (both arms)."""
    episode = generated_episode(GT_CONFIG, "bimanual-000")
    keypoints = {side: kp[:20] for side, kp in episode.keypoints_cam.items()}
    return episode.rendered.rgb[:20], keypoints, np.asarray(episode.meta.K), episode.rendered.arm_mask[:20]


def test_a_hand_lost_while_the_other_is_tracked_keeps_its_arm_masked(two_hands):
    """The left hand is tracked in every frame, the right only in every 8th (a hand resting
    still that the landmarker finds only now and then, as on the kitchen clip): the right
    arm's mask is carried into the frames that track only the left one, about as well as if
    it were tracked there, by ``lost_hand_carry_frames`` even where the carry into frames
    without any hand (``propagate_frames``) is one frame. Without it those frames are seeded
    by the left hand alone and nothing carries the right arm."""
    frames, keypoints, K, truth = two_hands
    T = len(frames)
    valid = {"left": np.ones(T, bool), "right": np.arange(T) % 8 == 0}
    lost = ~valid["right"]
    # raw masks (no post-processing), downscaled for speed
    settings = builtin(person_prior=False, max_side_px=160, propagate_frames=1)
    alone_settings = builtin(person_prior=False, max_side_px=160, propagate_frames=0, lost_hand_carry_frames=0)
    tracked = segment_arms(frames, keypoints, {side: np.ones(T, bool) for side in valid}, K, settings)
    alone = segment_arms(frames, keypoints, valid, K, alone_settings)
    carried = segment_arms(frames, keypoints, valid, K, settings)
    reference = median_iou(tracked[lost], truth[lost])
    assert median_iou(carried[lost], truth[lost]) >= 0.95 * reference
    assert median_iou(alone[lost], truth[lost]) <= 0.5 * reference  # the right arm is missing there
    assert (carried[valid["right"]] == alone[valid["right"]]).all()  # a frame that tracks both is left as it was


def test_an_untrusted_prior_is_kept_only_where_it_touches_a_hand():
    """In a chunk where the person prior is not trusted, its component that touches the
    frame's bones is kept with its values; a component away from the hand, one that covers
    more than ``prior_attached_max_area`` of the frame though it touches the hand, and every
    frame without bones lose it."""
    cfg = builtin()
    h, w = 60, 80
    prior = np.zeros((3, h, w), np.float32)
    bones = np.zeros((3, h, w), bool)
    bones[0, 20:24, 10:14] = True
    prior[0, 18:40, 12:20] = 0.9  # a forearm running on from the hand
    prior[0, 5:15, 60:75] = 0.9  # a red tray across the frame
    bones[1, 20:24, 10:14] = True
    prior[1, 10:55, 5:75] = 0.9  # the scene merged with the arm: 66 % of the frame
    prior[2, 18:40, 12:20] = 0.9  # no hand drawn in this frame
    kept = attached_prior(prior, bones, cfg)
    assert kept.dtype == np.float32 and kept.shape == prior.shape
    assert np.array_equal(kept[0, 18:40, 12:20], prior[0, 18:40, 12:20])
    assert not kept[0, 5:15, 60:75].any()
    assert not kept[1:].any()
    # the same frame with the cap lifted above the component's share keeps it
    lifted = attached_prior(prior[1:2], bones[1:2], builtin(prior_attached_max_area=0.7))
    assert np.array_equal(lifted[0], prior[1])


def test_recorded_arm_joints_lie_inside_the_mask(clip_truth, arm_chain):
    """Where the source records the arm (EgoDex's shoulder, elbow, wrist), the projected
    upper arm and forearm lie inside the person mask for ≥ 95 % of their in-image length."""
    frames, keypoints, K, _ = clip_truth
    valid = {"right": np.ones(len(frames), bool)}
    masks = segment_arms(frames, keypoints, valid, K, builtin(person_prior=False), {"right": arm_chain})
    inside, total = 0, 0
    for t in range(len(frames)):
        uv = project(arm_chain[t], K)
        for a, b in zip(uv[:-1], uv[1:]):
            points = np.round(a + np.linspace(0, 1, 200)[:, None] * (b - a)).astype(int)
            seen = (
                (points[:, 0] >= 0)
                & (points[:, 0] < masks.shape[2])
                & (points[:, 1] >= 0)
                & (points[:, 1] < masks.shape[1])
            )
            total += seen.sum()
            inside += masks[t, points[seen, 1], points[seen, 0]].sum()
    assert total > 0 and inside / total >= 0.95


def test_an_upper_arm_from_behind_the_lens_is_drawn_to_the_border_and_widens():
    """A head-mounted camera has the shoulder about level with the lens (EgoDex: z ≤ 0): the
    upper arm is visible from the image border to the elbow. Its in-image centre line lies
    inside the drawn arm, and the arm is wider where it is nearer the camera."""
    K = np.array([[450.0, 0, 320], [0, 450, 180], [0, 0, 1]])
    shoulder, elbow, wrist = np.array([0.10, 0.30, -0.05]), np.array([0.05, 0.12, 0.35]), np.array([-0.05, 0.05, 0.45])
    drawn = draw_arms((360, 640), np.stack([shoulder, elbow, wrist]), K, 0.045)
    a, b = clip_to_near_plane(shoulder, elbow, ARM_NEAR_PLANE_M)
    assert a[2] == pytest.approx(ARM_NEAR_PLANE_M) and np.array_equal(b, elbow)
    points = a + np.linspace(0, 1, 2000)[:, None] * (b - a)
    line = project(points, K)
    uv = np.round(line).astype(int)
    seen = (uv[:, 0] >= 0) & (uv[:, 0] < 640) & (uv[:, 1] >= 0) & (uv[:, 1] < 360)
    assert seen.sum() > 100 and drawn[uv[seen, 1], uv[seen, 0]].all()
    # In perspective: where the bone crosses the bottom row it is nearer than the elbow, and
    # drawn at least its projected width there.
    z_bottom = points[np.argmin(np.abs(line[:, 1] - 359)), 2]
    assert drawn[-1].sum() >= 2 * 450 * 0.045 / z_bottom > 2 * 450 * 0.045 / elbow[2]
    assert not draw_arms(
        (360, 640), np.stack([shoulder, shoulder - [0, 0, 0.1]]), K, 0.045
    ).any()  # all behind the lens


def test_settings_override_by_name_and_reject_unknown_or_missing_keys():
    assert builtin(passes=1, background_offsets=[5, 10]).background_offsets == (5, 10)
    with pytest.raises(ConfigError, match=r"masks\.settings\.builtin\.grabcut_iters: unknown key"):
        BuiltinSegmenterSettings.from_params({**SHIPPED, "grabcut_iters": 3})
    with pytest.raises(ConfigError, match=r"masks\.settings\.builtin\.passes: missing"):
        BuiltinSegmenterSettings.from_params({k: v for k, v in SHIPPED.items() if k != "passes"})


def test_a_frame_ignores_an_episode_entry_off_its_shoulder_side():
    """The kitchen clip's failure: the most-moving border (the counter's parallax at the
    left, mid-height) lies 57° from a wrist's shoulder direction (down-left); at the shipped
    45° the frame's corridor follows its own forearm instead, at 90° it took the border."""
    from ego2robot.visual.masks.corridors import entry_agrees

    wrist, entry = np.array([320.0, 180.0]), np.array([20.0, 160.0])
    toward = np.array([-0.6, 0.8])
    assert not entry_agrees(entry, wrist, toward, 45.0)
    assert entry_agrees(entry, wrist, toward, 90.0)
    assert entry_agrees(entry, wrist, None, 45.0)  # no shoulder direction: the entry stands


def test_a_swapped_label_does_not_turn_a_straight_forearm_around():
    """A left forearm reaching right from the lower left, its hand labelled "right" (the
    estimator's least reliable output on small hands): the exit continues the hand's axis
    to the bottom-left border, as it does with the true label."""
    from ego2robot.geometry.camera import intrinsics_from_fovy
    from ego2robot.visual.masks.corridors import forearm_exit
    from ego2robot.visual.masks.corridors import shoulder_direction as shoulder_direction_of
    from ego2robot.visual.masks.skeleton import WRIST

    K = intrinsics_from_fovy(640, 360, 60.0)
    cfg = builtin()
    wrist_cam = np.array([0.02, 0.12, 0.45])
    uv = np.full((21, 2), np.nan)
    uv[WRIST] = project(wrist_cam[None], K)[0]
    uv[9] = uv[WRIST] + [15.0, -5.0]  # middle knuckle right of the wrist and a little up
    axis = np.array([-15.0, 5.0]) / np.hypot(15.0, 5.0)  # the hand's axis continued past the wrist
    # the right shoulder's direction lies more than 90° from that axis: the label alone
    # would have sent the corridor toward the lower right, across the scene
    assert shoulder_direction_of(wrist_cam, K, "right", cfg) @ axis < 0
    for label in ("left", "right"):
        exit_uv = forearm_exit(uv, wrist_cam, K, label, (360, 640), cfg)
        direction = (exit_uv - uv[WRIST]) / np.linalg.norm(exit_uv - uv[WRIST])
        assert direction @ axis > 0.99, (label, exit_uv)


def _hand_scene(forearm_colour: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(frame, uv, wrist_cam): a grey, textured 360 × 640 frame with a skin-coloured hand
    whose fingers point up, its wrist at (400, 250), and a forearm of ``forearm_colour``
    running from the wrist down-right to the right border (the hand's axis points straight
    down: a bent wrist, the geometric corridor's guess)."""
    import cv2

    from ego2robot.geometry.camera import intrinsics_from_fovy

    rng = np.random.default_rng(3)
    frame = rng.integers(60, 110, (360, 640, 3)).astype(np.uint8)  # grey scene, a little noise
    skin = (205, 150, 120)
    wrist = np.array([400.0, 250.0])
    uv = np.full((21, 2), np.nan)
    uv[0] = wrist
    for k in range(1, 21):  # a fan of keypoints above the wrist: the hand's hull
        uv[k] = wrist + [(k % 5 - 2) * 9.0, -12.0 - 2.0 * (k // 5) * 6.0]
    uv[9] = wrist + [0.0, -30.0]  # the middle knuckle straight above the wrist: the axis points down
    cv2.line(frame, (400, 250), (660, 330), forearm_colour, 30)
    cv2.fillConvexPoly(frame, cv2.convexHull(np.round(uv).astype(np.int32)), skin)
    K = intrinsics_from_fovy(640, 360, 60.0)
    z = 0.45
    wrist_cam = np.array([(wrist[0] - K[0, 2]) * z / K[0, 0], (wrist[1] - K[1, 2]) * z / K[1, 1], z])
    return frame, uv, wrist_cam


def test_the_corridor_follows_a_bare_forearm_not_a_sleeve():
    """The hand's colour continued to the border decides where a bare forearm leaves the
    image (the right border, where the drawn forearm ends, not the bottom the bent wrist's
    axis points to); a sleeve of another colour leaves the geometric guess alone."""
    from ego2robot.geometry.camera import intrinsics_from_fovy
    from ego2robot.visual.masks.corridors import colour_entry

    cfg = builtin()
    K = intrinsics_from_fovy(640, 360, 60.0)
    geometric = np.array([400.0, 359.0])
    frame, uv, wrist_cam = _hand_scene((200, 148, 118))
    projected = {"right": (uv[None], np.ones(1, bool))}
    exit_uv = colour_entry(frame, "right", 0, projected, geometric, wrist_cam[2], float(K[1, 1]), cfg)
    assert exit_uv[0] == pytest.approx(639, abs=1), exit_uv
    assert 280 < exit_uv[1] < 340, exit_uv
    frame, uv, wrist_cam = _hand_scene((40, 60, 160))  # a blue sleeve
    assert colour_entry(frame, "right", 0, projected, geometric, wrist_cam[2], float(K[1, 1]), cfg) is geometric


def test_the_other_hand_and_a_skin_patch_do_not_pull_the_corridor():
    """The other tracked hand shares the skin's colour but is not this hand's forearm, and a
    strip whose last two thirds cross a skin-coloured patch is not one either (every third
    of a strip must have the hand's colour, not its mean)."""
    import cv2

    from ego2robot.geometry.camera import intrinsics_from_fovy
    from ego2robot.visual.masks.colour import colour_index
    from ego2robot.visual.masks.corridors import colour_entry, hand_colour_posterior, strip_score
    from ego2robot.visual.masks.skeleton import keypoint_hull

    cfg = builtin()
    K = intrinsics_from_fovy(640, 360, 60.0)
    f = float(K[1, 1])
    geometric = np.array([400.0, 359.0])
    skin = (205, 150, 120)
    d = np.array([260.0, 80.0]) / np.hypot(260.0, 80.0)  # where the sleeve runs
    frame, uv, wrist_cam = _hand_scene((40, 60, 160))
    alone = {"right": (uv[None], np.ones(1, bool))}

    # A skin-coloured patch over the strip's last two thirds (past a sleeved first third).
    patched = frame.copy()
    a, b = uv[0] + 90 * d, uv[0] + 230 * d
    cv2.line(patched, tuple(np.round(a).astype(int)), tuple(np.round(b).astype(int)), skin, 30)
    index = colour_index(patched[None], 16)[0]
    posterior = hand_colour_posterior(index, keypoint_hull((360, 640), uv), uv[0], f, wrist_cam[2], 16)
    halfwidth, length = 0.5 * f * cfg.wrist_radius_m / wrist_cam[2], f * cfg.forearm_length_m / wrist_cam[2]
    start = uv[0] + halfwidth * d
    along = start[None] + np.linspace(0, length, 60)[:, None] * d[None]
    inside = (along[:, 0] < 640) & (along[:, 1] < 360)
    mean = posterior[np.round(along[inside, 1]).astype(int), np.round(along[inside, 0]).astype(int)].mean()
    assert mean > cfg.forearm_colour_min  # a mean alone would take it
    assert strip_score(posterior, start, d, length, halfwidth) < cfg.forearm_colour_min
    assert colour_entry(patched, "right", 0, alone, geometric, wrist_cam[2], f, cfg) is geometric

    # The other hand lying along that direction from just past the wrist: its own hull.
    other = uv[0] + np.linspace(15, 200, 21)[:, None] * d[None] + np.tile([[0, -24], [0, 24], [0, 0]], (7, 1))
    crossed = frame.copy()
    cv2.fillConvexPoly(crossed, cv2.convexHull(np.round(other).astype(np.int32)), skin)
    both = {"right": (uv[None], np.ones(1, bool)), "left": (other[None], np.ones(1, bool))}
    assert colour_entry(crossed, "right", 0, both, geometric, wrist_cam[2], f, cfg) is geometric
    assert (
        colour_entry(crossed, "right", 0, alone, geometric, wrist_cam[2], f, cfg) is not geometric
    )  # untracked, it would


def test_a_shadowed_forearm_is_found_by_the_skin_the_episode_has_seen():
    """A lit hand whose forearm lies in shadow shares no colour with it (the kitchen clip's
    right counter); the episode's skin model, learnt from every tracked hand, knows the
    shaded skin from the other hand and the corridor follows the forearm to the border."""
    import cv2

    from ego2robot.geometry.camera import intrinsics_from_fovy
    from ego2robot.visual.masks.corridors import colour_entry, episode_skin_table

    cfg = builtin()
    K = intrinsics_from_fovy(640, 360, 60.0)
    f = float(K[1, 1])
    geometric = np.array([400.0, 359.0])
    shade = (70, 48, 36)
    frame, uv, wrist_cam = _hand_scene(shade)
    other = uv - [300.0, 0.0]  # the other hand, in the shade at the left
    cv2.fillConvexPoly(frame, cv2.convexHull(np.round(other).astype(np.int32)), shade)
    projected = {"right": (uv[None], np.ones(1, bool)), "left": (other[None], np.ones(1, bool))}
    hands = {side: (np.broadcast_to(wrist_cam, (1, 21, 3)), np.ones(1, bool)) for side in projected}
    assert colour_entry(frame, "right", 0, projected, geometric, wrist_cam[2], f, cfg) is geometric
    skin = episode_skin_table(frame[None], projected, hands, f, max(cfg.colour_bins // 2, 4))
    exit_uv = colour_entry(frame, "right", 0, projected, geometric, wrist_cam[2], f, cfg, skin)
    assert exit_uv[0] == pytest.approx(639, abs=1) and 280 < exit_uv[1] < 340, exit_uv
