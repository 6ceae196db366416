"""Built-in CPU arm segmenter (App. A.4 ``masks.segmenter: builtin``): raw person masks.

No learned model: the person is found from the hand keypoints, camera-compensated motion
and a per-episode colour model, all on the CPU, at a working resolution whose long side is
at most ``max_side_px`` (the mask is upsampled back to the input size).

1. **Skeleton prior.** The 21 keypoints of each valid hand are projected with ``K``
   (OpenCV camera frame → pixels) and drawn as bones whose width follows the depth; these
   pixels are the person for certain.
2. **Motion.** The head camera moves, so every frame ``t`` gets a background estimate: the
   frames ``t ± offsets`` are warped onto it by a homography (Shi–Tomasi corners tracked by
   pyramidal Lucas–Kanade, RANSAC; seeded by the chain of frame-to-frame homographies;
   :mod:`ego2robot.visual.homography`) and the per-pixel median is taken. ``diff`` = the
   largest absolute RGB difference of frame ``t`` to that background. The moving hand and
   forearm stand out; the upper arm (sleeve) covers its pixels in most frames, so the
   median contains it and motion misses it.
3. **Arm corridor.** Where the arm leaves the image is estimated per episode and hand: the
   border pixels on that hand's side that move most often. Each frame, a tapered polygon
   from the wrist (about the forearm's radius) to that entry point (a fraction of the image
   size), together with the hull of the keypoints, bounds where the person can be.
4. **Colour model.** Colour separates skin and sleeve from the scene better than motion
   does, but the colours vary per episode, so a 3-D RGB histogram is learnt per episode:
   person = bone pixels and strongly moving pixels inside the corridors, scene = pixels
   outside a widened corridor. Its posterior marks the static sleeve that motion missed.
5. **Per-frame GrabCut** inside the corridor (outside = definite background), seeded by the
   bones and strong motion (definite person) and by colour or weak motion (probable
   person); only components touching the bones are kept. A second pass relearns the
   colour model from the first pass's masks (self-training) and segments again.

Frames without a valid hand get an empty mask. The result is the raw mask stack that App.
A.4 post-processing (:mod:`ego2robot.visual.masks.postprocess`) then cleans.

The steps live in their own modules: 1 :mod:`~ego2robot.visual.masks.skeleton`, 2
:mod:`~ego2robot.visual.masks.motion`, 3 :mod:`~ego2robot.visual.masks.corridors`, 4
:mod:`~ego2robot.visual.masks.colour`, 5 :mod:`~ego2robot.visual.masks.grabcut`, the person
prior :mod:`~ego2robot.visual.masks.prior` and the carrying of masks
:mod:`~ego2robot.visual.masks.propagation`; this module runs them on a chunk
(:func:`segment_arms`).
"""

from __future__ import annotations

import logging
from typing import Any

import cv2
import numpy as np

from ego2robot.errors import ShapeError
from ego2robot.geometry.camera import scale_intrinsics
from ego2robot.visual.masks.colour import colour_index, colour_posterior
from ego2robot.visual.masks.corridors import spatial_priors
from ego2robot.visual.masks.envelope import episode_allowed
from ego2robot.visual.masks.grabcut import segment_frame
from ego2robot.visual.masks.motion import motion_maps
from ego2robot.visual.masks.prior import attached_prior, person_prior_maps, prior_precision, prior_regions
from ego2robot.visual.masks.propagation import propagate_masks
from ego2robot.visual.masks.settings import BuiltinSegmenterSettings, builtin_segmenter_settings
from ego2robot.visual.masks.skeleton import draw_arms, draw_bones, usable_hands

log = logging.getLogger(__name__)


def working_scale(height: int, width: int, max_side: int) -> float:
    """Downscale factor (≤ 1) that brings the long side to at most ``max_side``."""
    return min(1.0, max_side / max(height, width))


def resize_frames(frames: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(T, H, W, 3) → (T, h, w, 3) with area averaging; ``size`` = (h, w)."""
    h, w = size
    if frames.shape[1:3] == (h, w):
        return frames
    return np.stack([cv2.resize(f, (w, h), interpolation=cv2.INTER_AREA) for f in frames])


def segment_episode(
    frames: np.ndarray,
    bones: np.ndarray,
    region: np.ndarray,
    wide: np.ndarray,
    diffs: np.ndarray,
    prior: np.ndarray,
    cfg: BuiltinSegmenterSettings,
    hand_bones: dict[str, np.ndarray] | None = None,
) -> np.ndarray:
    """(T, h, w) bool masks at the working resolution: ``cfg.passes`` rounds of (learn the
    episode's colour model, find the seeds, GrabCut every frame).

    Seeds are the bones (certain) and, in every frame, the pixels the person prior is
    confident about that also move against the camera-compensated background and have the
    person's colour: the prior alone fires on skin-coloured floors and pans, which do not
    move with the arm. Around those seeds the prior's region (grown) is where GrabCut may
    put the person; a frame without bones and without such seeds gets an empty mask."""
    index = colour_index(frames, cfg.colour_bins)
    moving = diffs > cfg.motion_weak
    # First colour labels: bones, strong motion inside the corridors, and the moving part
    # of the prior's confident pixels vs. outside the widened regions (static sleeve pixels
    # are in neither, so they do not vote).
    person = bones | (region & (diffs > cfg.motion_strong)) | ((prior > cfg.prior_seed) & moving)
    scene = ~wide
    masks = np.zeros(bones.shape, bool)
    erode, dilate = np.ones((3, 3), np.uint8), np.ones((7, 7), np.uint8)
    seeded = np.zeros(len(frames), bool)
    for _ in range(cfg.passes):
        table = colour_posterior(index, person, scene, cfg.colour_bins)
        for t in range(len(frames)):
            colour = table[index[t]]
            seeds = bones[t] | ((prior[t] > cfg.prior_seed) & moving[t] & (colour > cfg.colour_prob))
            seeded[t] = seeds.any()
            masks[t] = segment_frame(frames[t], seeds, region[t] | seeds, diffs[t], colour, prior[t], cfg)
        # Self-training: the next colour model learns from this pass's masks, away from
        # their uncertain boundaries; now the static sleeve votes for the person too.
        person = bones | np.stack([cv2.erode(m.astype(np.uint8), erode) > 0 for m in masks])
        scene = ~np.stack([cv2.dilate(m.astype(np.uint8), dilate) > 0 for m in masks])
    return propagate_masks(frames, masks, seeded, diffs, lambda t: table[index[t]], cfg, hand_bones)


def upsample_masks(masks: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(T, h, w) bool → (T, H, W) bool by bilinear interpolation thresholded at ½ (smoother
    edges than nearest neighbour); ``size`` = (H, W)."""
    H, W = size
    if masks.shape[1:] == (H, W):
        return masks
    out = np.zeros((len(masks), H, W), bool)
    for t in np.flatnonzero(masks.reshape(len(masks), -1).any(axis=1)):
        out[t] = cv2.resize(masks[t].astype(np.float32), (W, H), interpolation=cv2.INTER_LINEAR) > 0.5
    return out


def segment_arms(
    frames: np.ndarray,
    keypoints_cam: dict[str, np.ndarray],
    valid: dict[str, np.ndarray],
    K: np.ndarray,
    settings: BuiltinSegmenterSettings | dict[str, Any],
    arm_joints: dict[str, np.ndarray] | None = None,
    envelope_settings: Any = None,
) -> np.ndarray:
    """frames (T,H,W,3) uint8 RGB; keypoints_cam[hand] (T,21,3) float metres in the OpenCV
    camera frame (x right, y down, z forward), NaN where missing; valid[hand] (T,) bool; K 3x3
    pixel intrinsics; ``arm_joints[hand]`` (T, k, 3), when the source records the arm (e.g.
    EgoDex's shoulder, elbow and wrist), drawn as certain person, and with
    ``envelope_settings`` (:class:`~ego2robot.visual.masks.envelope.EnvelopeSettings`) the
    corridors, the prior and the masks kept where the skeleton allows the person. Returns
    (T,H,W) bool raw masks (before A.4 post-processing).

    Frames without a tracked hand get the mask of the nearest tracked one carried by optical
    flow (``propagate_frames``), a hand lost while another is tracked its own mask the same
    way (``lost_hand_carry_frames``, :func:`~ego2robot.visual.masks.propagation.propagate_masks`), and, where the person prior
    agrees with the keypoints in the chunk (``prior_min_precision``), its confident pixels seed
    GrabCut in every frame: every arm of the person, not only the tracked ones, as A.4's
    "person" prompt. Where it does not agree, only its components touching a hand are kept
    (``prior_attached``, :func:`~ego2robot.visual.masks.prior.attached_prior`). A chunk without
    any tracked hand or recorded arm gets empty masks."""
    cfg = builtin_segmenter_settings(settings)
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise ShapeError("frames", "(T, H, W, 3)", frames.shape)
    T, H, W = frames.shape[:3]
    hands = usable_hands(keypoints_cam, valid, T)
    if T == 0 or not (hands or arm_joints):
        return np.zeros((T, H, W), bool)

    scale = working_scale(H, W, cfg.max_side_px)
    shape = (max(1, round(H * scale)), max(1, round(W * scale)))
    small = resize_frames(frames.astype(np.uint8), shape)
    Ks = scale_intrinsics(K, scale)

    hand_bones = {side: np.zeros((T, *shape), bool) for side in hands}
    for side, (kp, ok) in hands.items():
        for t in np.flatnonzero(ok):
            hand_bones[side][t] = draw_bones(shape, kp[t], Ks, cfg.bone_radius_m)
    bones = np.zeros((T, *shape), bool)
    for drawn in hand_bones.values():
        bones |= drawn
    for side, chain in (arm_joints or {}).items():
        chain = np.asarray(chain, float)
        if chain.ndim != 3 or chain.shape[0] != T or chain.shape[2] != 3:
            raise ShapeError(f"arm_joints[{side!r}]", f"({T}, k, 3)", chain.shape)
        for t in range(T):
            bones[t] |= draw_arms(shape, chain[t], Ks, cfg.arm_radius_m)
    if not bones.any():
        # Nothing to check the prior against (a chunk without a tracked hand): it is not
        # used alone, since on egocentric frames it fires on skin-coloured floors and pans.
        return np.zeros((T, H, W), bool)
    prior = person_prior_maps(small) if cfg.person_prior else np.zeros((T, *shape), np.float32)
    # The tracker avoids the bones only: an untrusted prior may cover most of the scene.
    diffs = motion_maps(small, bones, cfg.background_offsets)
    region, wide = spatial_priors(shape, hands, Ks, diffs, cfg, small)
    region |= bones
    wide |= bones
    if cfg.person_prior:
        precision = prior_precision(prior, bones, region, cfg)
        trusted = precision >= cfg.prior_min_precision
        if not trusted:  # the prior disagrees with the keypoints here (e.g. it calls the scene a person)
            prior = attached_prior(prior, bones, cfg) if cfg.prior_attached else np.zeros_like(prior)
        if prior.any():
            near, far = prior_regions(prior, cfg)
            region |= near
            wide |= far
        log.debug(
            "person prior: %.2f of it inside the arm corridors, %s",
            precision,
            "used" if trusted else "used where it touches a hand" if prior.any() else "not used",
        )
    envelope = None
    if envelope_settings is not None and envelope_settings.enabled:
        # With a recorded arm, GrabCut and the prior stay inside its envelope: the prior's
        # skin-coloured table lies outside (ego2robot.visual.masks.envelope). The grip guard
        # is not GrabCut's background: it holds finger edges, whose colour would teach the
        # background model skin (the synthetic IoU fell to 0.13); it only cuts the result.
        if arm_joints:
            recorded = episode_allowed(shape, hands, arm_joints, Ks, envelope_settings, grip=False)
            region &= recorded
            wide &= recorded | bones
            prior = np.where(recorded, prior, 0.0).astype(prior.dtype)
        envelope = episode_allowed(shape, hands, arm_joints or {}, Ks, envelope_settings)
    masks = segment_episode(small, bones, region, wide, diffs, prior, cfg, hand_bones)
    if envelope is not None:
        masks &= envelope
    return upsample_masks(masks, (H, W))
