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
A.4 post-processing (:mod:`ego2robot.visual.mask_postprocess`) then cleans.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Any

import cv2
import numpy as np

from ego2robot.errors import ConfigError, ShapeError
from ego2robot.geometry.camera import project, scale_intrinsics
from ego2robot.visual.homography import FrameTracker, TrackerSettings

# OpenPose/MANO hand skeleton: (parent, child) keypoint indices.
BONES: tuple[tuple[int, int], ...] = (
    (0, 1), (1, 2), (2, 3), (3, 4),
    (0, 5), (5, 6), (6, 7), (7, 8),
    (0, 9), (9, 10), (10, 11), (11, 12),
    (0, 13), (13, 14), (14, 15), (15, 16),
    (0, 17), (17, 18), (18, 19), (19, 20),
    (5, 9), (9, 13), (13, 17),
)  # fmt: skip
WRIST = 0
log = logging.getLogger(__name__)
GRABCUT_RNG_SEED = 0  # OpenCV RNG seed before each GrabCut (see grabcut)
# Step 2's homographies: corners 7 px (a 15 × 15 square) clear of the bones, a fit from 8 tracks.
MOTION_TRACKER = TrackerSettings(max_corners=400, exclude_margin_px=7, ransac_px=1.5, min_tracks=8, min_inliers=0)


@dataclass(frozen=True)
class BuiltinSegmenterSettings:
    """Tunable numbers of the built-in segmenter (params.yaml ``masks.settings.builtin``)."""

    max_side_px: int = 480  # working resolution: long side at most this many pixels
    bone_radius_m: float = 0.005  # half-width of a drawn bone, metres (finger radius is ~8 mm)
    wrist_radius_m: float = 0.06  # corridor half-width at the wrist, metres (forearm radius ~3 cm, plus slack)
    entry_halfwidth: float = 0.3  # corridor half-width at the image border, fraction of min(H, W)
    background_offsets: tuple[int, ...] = (12, 20, 30, 45, 60)  # frames before/after t for the background
    motion_weak: float = 15.0  # diff (grey levels) above which a pixel is probably moving
    motion_strong: float = 40.0  # diff above which a pixel is moving for certain
    colour_bins: int = 32  # histogram bins per RGB channel of the colour model
    colour_prob: float = 0.5  # colour posterior above which a corridor pixel is probably person
    grabcut_iterations: int = 4  # GrabCut iterations per frame
    passes: int = 2  # colour-model passes (the second learns from the first's masks)
    person_prior: bool = True  # use the learned person prior (MediaPipe selfie segmentation)
    prior_seed: float = 0.8  # prior above which a pixel seeds the person (with colour support)
    prior_probable: float = 0.4  # prior above which a pixel is probably the person
    prior_region: float = 0.15  # prior above which (grown by region_grow) GrabCut may put the person
    region_grow: float = 0.06  # growth of the prior's region, fraction of min(H, W)
    arm_radius_m: float = 0.045  # half-width of a drawn forearm / upper-arm bone, metres
    prior_min_precision: float = 0.5  # the prior is trusted in a chunk only if this share of it lies in the arm corridors
    prior_attached: bool = True  # in a chunk where it is not trusted, keep the prior's components touching a hand
    prior_attached_max_area: float = 0.2  # ...unless such a component covers more than this share of the frame
    shoulder_offset_m: tuple[float, ...] = (0.18, 0.25, 0.0)  # right shoulder in a head camera's frame (x mirrored for the left), metres
    entry_max_angle_deg: float = 45.0  # a frame uses the episode's entry point only within this angle of its shoulder direction
    propagate_frames: int = 15  # a mask is carried by optical flow into at most this many seedless frames either side
    lost_hand_carry_frames: int = 45  # a hand lost while another is tracked: its own mask is carried at most this far
    forearm_colour: bool = True  # a frame's corridor may follow the hand's colour on to the border
    forearm_length_m: float = 0.25  # strip scored per candidate forearm direction, metres at the wrist's depth
    forearm_colour_min: float = 0.5  # hand-colour posterior every third of a strip must average to be the forearm
    forearm_colour_margin: float = 0.15  # ...and by which it must beat the strip along the geometric direction


def mask_iou(predicted: np.ndarray, truth: np.ndarray) -> float:
    """|P ∩ G| / |P ∪ G| of two boolean masks (1 when both are empty): how well a person
    mask matches the ground truth (benchmarks/visual.py, ``metrics/visual.json``)."""
    union = np.logical_or(predicted, truth).sum()
    return float(np.logical_and(predicted, truth).sum() / union) if union else 1.0


def resolve_settings(settings: dict[str, Any] | None) -> BuiltinSegmenterSettings:
    """Defaults overridden by name from ``settings``; an unknown key is a ConfigError."""
    defaults = BuiltinSegmenterSettings()
    known = {f.name for f in fields(BuiltinSegmenterSettings)}
    overrides: dict[str, Any] = {}
    for key, value in (settings or {}).items():
        name = f"masks.settings.builtin.{key}"
        if key not in known:
            raise ConfigError(name, "unknown setting")
        try:  # YAML gives lists and may give 4 for 4.0: cast to the default's type
            if key == "background_offsets":
                value = tuple(int(v) for v in value)
                positive = bool(value) and all(v > 0 for v in value)
            elif key == "shoulder_offset_m":
                value = tuple(float(v) for v in value)
                positive = len(value) == 3
            elif key in ("person_prior", "forearm_colour", "prior_attached"):
                value, positive = bool(value), True
            elif key in ("propagate_frames", "lost_hand_carry_frames"):
                value = int(value)
                positive = value >= 0
            else:
                value = type(getattr(defaults, key))(value)
                positive = value > 0
        except (TypeError, ValueError):
            raise ConfigError(name, f"not a valid value: {value!r}") from None
        if not positive:
            raise ConfigError(name, f"must be positive, got {value!r}")
        overrides[key] = value
    return replace(defaults, **overrides)


# ---------------------------------------------------------------------------------------
# Working resolution


def working_scale(height: int, width: int, max_side: int) -> float:
    """Downscale factor (≤ 1) that brings the long side to at most ``max_side``."""
    return min(1.0, max_side / max(height, width))


def resize_frames(frames: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(T, H, W, 3) → (T, h, w, 3) with area averaging; ``size`` = (h, w)."""
    h, w = size
    if frames.shape[1:3] == (h, w):
        return frames
    return np.stack([cv2.resize(f, (w, h), interpolation=cv2.INTER_AREA) for f in frames])


# ---------------------------------------------------------------------------------------
# 1. Skeleton prior


def draw_bones(shape: tuple[int, int], keypoints: np.ndarray, K: np.ndarray, radius_m: float) -> np.ndarray:
    """(h, w) bool: the hand skeleton of one frame's (21, 3) keypoints, bones drawn with a
    width of ``radius_m`` at their depth."""
    canvas = np.zeros(shape, np.uint8)
    uv = project(keypoints, K)
    f = float(K[1, 1])
    for i, j in BONES:
        if not (np.isfinite(uv[i]).all() and np.isfinite(uv[j]).all()):
            continue
        z = 0.5 * (keypoints[i, 2] + keypoints[j, 2])
        thickness = int(np.clip(round(2 * f * radius_m / z), 1, max(shape)))
        a, b = _pixel(uv[i], shape), _pixel(uv[j], shape)
        cv2.line(canvas, a, b, 1, thickness)
    return canvas.astype(bool)


def _pixel(uv: np.ndarray, shape: tuple[int, int]) -> tuple[int, int]:
    """Integer pixel of a point, clamped to a generous margin so OpenCV can draw it."""
    limit = 4 * max(shape)
    return int(np.clip(round(uv[0]), -limit, limit)), int(np.clip(round(uv[1]), -limit, limit))


# ---------------------------------------------------------------------------------------
# 2. Camera-compensated motion


def motion_maps(frames: np.ndarray, person_prior: np.ndarray, offsets: tuple[int, ...]) -> np.ndarray:
    """(T, h, w) float32 ``diff``: largest absolute RGB difference of each frame to the
    median of the frames ``t ± offsets`` warped onto it (camera motion compensated). Pixels
    no warped frame reaches get 0."""
    T, h, w = frames.shape[:3]
    grey = [cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in frames]
    tracker = FrameTracker(grey, person_prior, MOTION_TRACKER)
    ones = np.ones((h, w), np.uint8)
    diffs = np.zeros((T, h, w), np.float32)
    for t in range(T):
        warped = []
        for s in sorted({t - o for o in offsets} | {t + o for o in offsets}):
            if s < 0 or s >= T:
                continue
            H = tracker.homography(s, t)
            if H is None:  # too few tracks: the chain of frame-to-frame steps
                H = tracker.chained(s, t)
            image = cv2.warpPerspective(frames[s], H, (w, h)).astype(np.float32)
            image[cv2.warpPerspective(ones, H, (w, h)) == 0] = np.nan
            warped.append(image)
        if not warped:
            continue
        background = nan_median(np.stack(warped))
        delta = np.abs(frames[t].astype(np.float32) - background).max(axis=2)
        diffs[t] = np.where(np.isfinite(delta), delta, 0.0)
    return diffs


def nan_median(stack: np.ndarray) -> np.ndarray:
    """Median over axis 0 ignoring NaN (NaN where all are NaN). Sorting puts NaN last, so
    the median of the n finite values sits at ranks (n-1)//2 and n//2 — much faster than
    ``np.nanmedian`` on a short axis."""
    ordered = np.sort(stack, axis=0)
    n = np.isfinite(stack).sum(axis=0)
    lo = np.take_along_axis(ordered, np.maximum(n - 1, 0)[None] // 2, axis=0)[0]
    hi = np.take_along_axis(ordered, (n // 2)[None], axis=0)[0] if len(stack) > 1 else lo
    hi = np.where(n > 1, hi, lo)
    return np.where(n > 0, 0.5 * (lo + hi), np.nan)


# ---------------------------------------------------------------------------------------
# 3. Arm corridor


def border_mask(shape: tuple[int, int], width: int = 4) -> np.ndarray:
    """(h, w) bool: the ``width``-pixel frame of the image."""
    mask = np.zeros(shape, bool)
    mask[:width] = mask[-width:] = True
    mask[:, :width] = mask[:, -width:] = True
    return mask


def entry_point(side: str, wrists: np.ndarray, moving: np.ndarray, shape: tuple[int, int], sides: int) -> np.ndarray:
    """(x, y) pixel where one hand's arm leaves the image: the border pixels that move most
    often (``moving``: (h, w) count of frames with strong motion), on the hand's side of its
    median wrist when two hands share the image. Without border motion: the bottom edge,
    a quarter of the width out from the wrist (where a forearm of a seated person enters)."""
    h, w = shape
    ys, xs = np.nonzero(border_mask(shape))
    cx = float(np.nanmedian(wrists[:, 0])) if np.isfinite(wrists).any() else w / 2
    weights = moving[ys, xs].astype(float)
    if sides > 1:
        weights *= (xs > cx) if side == "right" else (xs < cx)
    if weights.max(initial=0) < 3:
        out = cx + (0.25 if side == "right" else -0.25) * w
        return np.array([np.clip(out, 0, w - 1), h - 1.0])
    top = weights > 0.5 * weights.max()
    return np.array([np.average(xs[top], weights=weights[top]), np.average(ys[top], weights=weights[top])])


MIDDLE_MCP = 9  # the middle finger's knuckle: wrist → knuckle is the hand's axis


def shoulder_direction(wrist: np.ndarray, K: np.ndarray, side: str, cfg: BuiltinSegmenterSettings) -> np.ndarray | None:
    """Unit image direction at the wrist pixel of the 3-D line from the wrist (camera
    frame, metres) toward where that side's shoulder sits relative to a head camera
    (``shoulder_offset_m``, x mirrored for the left): the derivative of the projection,
    d/ds π(w + s v) at s = 0 = (fx (v_x w_z − w_x v_z), fy (v_y w_z − w_y v_z)) / w_z²."""
    if not (np.isfinite(wrist).all() and wrist[2] > 0):
        return None
    x, y, z = cfg.shoulder_offset_m
    v = np.array([x if side == "right" else -x, y, z]) - wrist
    d = np.array([K[0, 0] * (v[0] * wrist[2] - wrist[0] * v[2]), K[1, 1] * (v[1] * wrist[2] - wrist[1] * v[2])])
    norm = float(np.linalg.norm(d))
    return d / norm if norm > 1e-9 else None


def border_exit(start: np.ndarray, d: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Where the ray from ``start`` (x, y) in unit direction ``d`` leaves the image."""
    h, w = shape
    steps = []
    for k, limit in ((0, w - 1), (1, h - 1)):
        if d[k] > 1e-9:
            steps.append((limit - start[k]) / d[k])
        elif d[k] < -1e-9:
            steps.append(-start[k] / d[k])
    step = max(min(steps), 0.0) if steps else 0.0
    return np.clip(start + step * d, 0, [w - 1, h - 1])


def entry_on_shoulder_side(entry: np.ndarray, wrists_uv: np.ndarray, wrists: np.ndarray, K: np.ndarray, side: str,
                           cfg: BuiltinSegmenterSettings) -> bool:  # fmt: skip
    """Whether the episode's entry point lies within 90° of the shoulder's direction as
    seen from the median wrist (True when that direction is unknown)."""
    toward = shoulder_direction(np.nanmedian(wrists, axis=0), K, side, cfg)
    if toward is None:
        return True
    return float((entry - np.nanmedian(wrists_uv, axis=0)) @ toward) >= 0.0


def entry_agrees(entry: np.ndarray, wrist_uv: np.ndarray, toward: np.ndarray | None, max_angle_deg: float) -> bool:
    """Whether the direction from one frame's wrist pixel to the episode's entry point lies
    within ``max_angle_deg`` of that frame's shoulder direction (True when either is unknown)."""
    along = entry - wrist_uv
    length = float(np.linalg.norm(along)) if np.isfinite(along).all() else 0.0
    if toward is None or length < 1.0:
        return True
    return float(along @ toward) / length >= float(np.cos(np.deg2rad(max_angle_deg)))


def forearm_exit(uv: np.ndarray, wrist: np.ndarray, K: np.ndarray, side: str, shape: tuple[int, int],
                 cfg: BuiltinSegmenterSettings, min_axis_px: float = 3.0) -> np.ndarray | None:  # fmt: skip
    """Where the forearm leaves the image, from one frame's projected keypoints ``uv``
    (21, 2) and 3-D wrist: along the hand's axis (middle knuckle → wrist) continued past the
    wrist when that points within 90° of the shoulder's direction (a straight wrist),
    else toward the shoulder (a bent wrist: in a grasp from the side the hand's axis is
    across the forearm). None when neither direction is known."""
    if not np.isfinite(uv[WRIST]).all():
        return None
    toward_shoulder = shoulder_direction(wrist, K, side, cfg)
    other_shoulder = shoulder_direction(wrist, K, "left" if side == "right" else "right", cfg)
    axis = uv[WRIST] - uv[MIDDLE_MCP]
    length = float(np.linalg.norm(axis)) if np.isfinite(axis).all() else 0.0
    d = axis / length if length >= min_axis_px else None
    # Either shoulder may be the hand's: a small egocentric hand's left/right label is the
    # estimator's least reliable output, and a swapped label must not turn a straight wrist's
    # axis around.
    towards = [v for v in (toward_shoulder, other_shoulder) if v is not None]
    if d is None or (towards and max(float(d @ v) for v in towards) < 0.0):
        d = toward_shoulder
    return None if d is None else border_exit(uv[WRIST], d, shape)


FOREARM_DIRECTIONS = 36  # candidate forearm directions scored per frame, every 10°
FOREARM_SAMPLES = (12, 5)  # points per strip: along the forearm, across it
STRIP_PARTS = 3  # pieces along a strip, each of which must have the hand's colour
SCENE_DISTANCE_M = 0.2  # pixels farther than this from every wrist (at its depth) stand for the scene in the skin models


def skin_bins(cfg: BuiltinSegmenterSettings) -> int:
    """Bins per channel of the skin models: half the episode model's (a hand has few pixels)."""
    return max(cfg.colour_bins // 2, 4)


def hand_interior(hull: np.ndarray) -> np.ndarray:
    """``hull`` eroded by a pixel: the hand's own colour, away from its edge."""
    return cv2.erode(hull.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0


def clear_wrist(far: np.ndarray, wrist_uv: np.ndarray, f: float, wrist_z: float) -> None:
    """Zero, in place, the disk of ``SCENE_DISTANCE_M`` around a wrist pixel in ``far``."""
    cv2.circle(far, _pixel(wrist_uv, far.shape), int(round(max(f * SCENE_DISTANCE_M / wrist_z, 4.0))), 0, -1)


def keypoint_hull(shape: tuple[int, int], uv: np.ndarray) -> np.ndarray:
    """(h, w) bool: the convex hull of one frame's projected keypoints ``uv`` (21, 2) (empty
    with fewer than three known)."""
    hull = np.zeros(shape, np.uint8)
    good = np.isfinite(uv).all(axis=1)
    if good.sum() >= 3:
        cv2.fillConvexPoly(hull, cv2.convexHull(np.round(uv[good]).astype(np.int32)), 1)
    return hull > 0


def hand_colour_posterior(index: np.ndarray, hull: np.ndarray, wrist_uv: np.ndarray, f: float, wrist_z: float,
                          bins: int) -> np.ndarray | None:  # fmt: skip
    """(h, w) float P(the hand's colour | pixel colour) in one frame, given its pixels' colour
    bins ``index`` (:func:`colour_index` at ``bins``): a colour model (:func:`colour_posterior`)
    of the pixels inside the hand's keypoint ``hull`` (:func:`hand_interior`) against the
    frame's pixels more than ``SCENE_DISTANCE_M`` (at the wrist's depth) from the wrist. A bare
    forearm has its hand's colour; a sleeve does not, and then no strip scores. None when the
    hull is too small to learn from."""
    inner = hand_interior(hull)
    if inner.sum() < 20:
        return None
    far = np.ones(hull.shape, np.uint8)
    clear_wrist(far, wrist_uv, f, wrist_z)
    return colour_posterior(index, inner, far > 0, bins)[index]


def strip_score(posterior: np.ndarray, start: np.ndarray, d: np.ndarray, length: float, halfwidth: float) -> float:
    """How surely a strip is the forearm: the strip from ``start`` along unit ``d`` for
    ``length`` pixels, ``halfwidth`` either side, cut into ``STRIP_PARTS`` pieces along its
    length; the lowest of the pieces' mean ``posterior`` (a forearm is the hand's colour all
    the way, a strip that crosses one skin-coloured patch is not). Points outside the image
    do not count; NaN when none is inside."""
    h, w = posterior.shape
    n_along, n_across = FOREARM_SAMPLES
    s = np.linspace(0.0, length, n_along)[:, None]
    c = np.linspace(-halfwidth, halfwidth, n_across)[None, :]
    normal = np.array([-d[1], d[0]])
    x = start[0] + s * d[0] + c * normal[0]
    y = start[1] + s * d[1] + c * normal[1]
    inside = (x >= 0) & (x <= w - 1) & (y >= 0) & (y <= h - 1)
    if not inside.any():
        return float("nan")
    values = np.zeros(x.shape)
    values[inside] = posterior[np.round(y[inside]).astype(int), np.round(x[inside]).astype(int)]
    means = [values[part][inside[part]].mean() for part in np.array_split(np.arange(n_along), STRIP_PARTS)
             if inside[part].any()]  # fmt: skip
    return float(min(means))


def forearm_exit_by_colour(posterior: np.ndarray, uv: np.ndarray, wrist_z: float, entry: np.ndarray, f: float,
                           cfg: BuiltinSegmenterSettings) -> np.ndarray | None:  # fmt: skip
    """Where one frame's forearm leaves the image judged by its pixels: of
    ``FOREARM_DIRECTIONS`` directions from the wrist pixel (the half-plane facing away from
    the fingers: the forearm continues the hand, it does not run back over it), the one whose
    strip (``forearm_length_m`` long, a forearm's half-width ``wrist_radius_m`` / 2 wide, from
    the wrist's edge outward) scores highest (:func:`strip_score`: the hand's colour along every
    third of it), when that score is at least ``forearm_colour_min`` and beats the strip toward
    the geometric ``entry`` by ``forearm_colour_margin``. None otherwise: the geometric
    direction stands."""
    wrist = uv[WRIST]
    if not (np.isfinite(wrist).all() and wrist_z > 0):
        return None
    length = f * cfg.forearm_length_m / wrist_z
    halfwidth = 0.5 * f * cfg.wrist_radius_m / wrist_z
    start_gap = halfwidth  # begin past the wrist crease, where the hand's own pixels end

    def score(d: np.ndarray) -> float:
        return strip_score(posterior, wrist + start_gap * d, d, length, halfwidth)

    along = entry - wrist
    norm = float(np.linalg.norm(along))
    geometric = score(along / norm) if norm > 1.0 else float("nan")
    axis = wrist - uv[MIDDLE_MCP]
    axis_norm = float(np.linalg.norm(axis)) if np.isfinite(axis).all() else 0.0
    best, best_d = -1.0, None
    for angle in np.arange(FOREARM_DIRECTIONS) * (2 * np.pi / FOREARM_DIRECTIONS):
        d = np.array([np.cos(angle), np.sin(angle)])
        if axis_norm >= 3.0 and float(d @ axis) < 0.0:
            continue
        value = score(d)
        if np.isfinite(value) and value > best:
            best, best_d = value, d
    if best_d is None or best < cfg.forearm_colour_min:
        return None
    if np.isfinite(geometric) and best < geometric + cfg.forearm_colour_margin:
        return None
    return border_exit(wrist, best_d, posterior.shape)


def corridor(
    shape: tuple[int, int],
    uv: np.ndarray,
    wrist_z: float,
    entry: np.ndarray,
    f: float,
    cfg: BuiltinSegmenterSettings,
    widen: float = 1.0,
) -> np.ndarray:
    """(h, w) bool: tapered polygon from the wrist pixel to (and past) the border entry
    point, united with the hull of the projected keypoints ``uv`` (21, 2)."""
    canvas = keypoint_hull(shape, uv).astype(np.uint8)
    wrist = uv[WRIST]
    if np.isfinite(wrist).all() and wrist_z > 0:
        along = entry - wrist
        length = np.linalg.norm(along)
        if length > 1:
            u = along / length
            n = np.array([-u[1], u[0]])
            r0 = widen * f * cfg.wrist_radius_m / wrist_z
            r1 = max(r0, widen * cfg.entry_halfwidth * min(shape))
            poly = np.array([wrist + r0 * n, entry + r1 * (n + u), entry + r1 * (u - n), wrist - r0 * n])
            cv2.fillConvexPoly(canvas, np.round(poly).astype(np.int32), 1)
    return cv2.dilate(canvas, np.ones((5, 5), np.uint8)) > 0


# ---------------------------------------------------------------------------------------
# 4. Colour model


def colour_index(frames: np.ndarray, bins: int) -> np.ndarray:
    """Histogram bin of every pixel: RGB quantised to ``bins`` levels per channel."""
    q = (frames.astype(np.int32) * bins) >> 8
    return (q[..., 0] * bins + q[..., 1]) * bins + q[..., 2]


def colour_posterior(index: np.ndarray, person: np.ndarray, scene: np.ndarray, bins: int) -> np.ndarray:
    """Lookup table bin → P(person | colour) from the labelled pixels, with the histograms
    smoothed by one bin (neighbouring colours are alike; shading shifts them) and equal
    priors (the label counts say nothing about the per-frame proportions)."""
    from scipy.ndimage import gaussian_filter

    size = bins**3
    hp = np.bincount(index[person], minlength=size).reshape(bins, bins, bins).astype(float)
    hs = np.bincount(index[scene], minlength=size).reshape(bins, bins, bins).astype(float)
    hp = gaussian_filter(hp, 1.0) / max(hp.sum(), 1.0)
    hs = gaussian_filter(hs, 1.0) / max(hs.sum(), 1.0)
    eps = 1e-7
    return ((hp + eps) / (hp + hs + 2 * eps)).ravel()


# ---------------------------------------------------------------------------------------
# 5. Per-frame GrabCut


def grabcut(frame: np.ndarray, labels: np.ndarray, iterations: int) -> np.ndarray:
    """GrabCut from an initial GC_* label map; (h, w) bool of (probable) foreground."""
    if not ((labels == cv2.GC_FGD) | (labels == cv2.GC_PR_FGD)).any():
        return np.zeros(labels.shape, bool)
    if not ((labels == cv2.GC_BGD) | (labels == cv2.GC_PR_BGD)).any():
        return np.ones(labels.shape, bool)
    # Only the box around the undecided pixels matters (the rest is definite background),
    # plus a margin of definite background for GrabCut's background model: a crop is faster.
    ys, xs = np.nonzero(labels != cv2.GC_BGD)
    margin = 8
    y0, y1 = max(ys.min() - margin, 0), min(ys.max() + margin + 1, labels.shape[0])
    x0, x1 = max(xs.min() - margin, 0), min(xs.max() + margin + 1, labels.shape[1])
    crop = labels[y0:y1, x0:x1].copy()
    if not ((crop == cv2.GC_BGD) | (crop == cv2.GC_PR_BGD)).any():
        out = np.zeros(labels.shape, bool)  # nothing to learn a background from
        out[y0:y1, x0:x1] = True
        return out
    bgd, fgd = np.zeros((1, 65)), np.zeros((1, 65))
    image = cv2.cvtColor(np.ascontiguousarray(frame[y0:y1, x0:x1]), cv2.COLOR_RGB2BGR)
    # GrabCut seeds its colour models by k-means from OpenCV's per-thread RNG, whose state
    # would otherwise carry over from every earlier call in the process: reseed, so a
    # frame's mask depends on the frame alone (not on which episodes this process ran before).
    cv2.setRNGSeed(GRABCUT_RNG_SEED)
    cv2.grabCut(image, crop, None, bgd, fgd, iterations, cv2.GC_INIT_WITH_MASK)
    out = np.zeros(labels.shape, bool)
    out[y0:y1, x0:x1] = (crop == cv2.GC_FGD) | (crop == cv2.GC_PR_FGD)
    return out


def keep_touching(mask: np.ndarray, seed: np.ndarray) -> np.ndarray:
    """Connected components of ``mask`` that overlap ``seed``."""
    _, labels = cv2.connectedComponents(mask.astype(np.uint8))
    keep = np.unique(labels[mask & seed])
    return np.isin(labels, keep[keep > 0])


def segment_frame(
    frame: np.ndarray,
    seeds: np.ndarray,
    region: np.ndarray,
    diff: np.ndarray,
    colour: np.ndarray,
    prior: np.ndarray,
    cfg: BuiltinSegmenterSettings,
) -> np.ndarray:
    """One frame's person mask: GrabCut inside ``region`` seeded by ``seeds`` (certain
    person: bones, confident prior), motion, the colour posterior ``colour`` (h, w) and the
    person prior ``prior`` (h, w); only the components that touch the seeds are kept."""
    if not seeds.any():
        return np.zeros(seeds.shape, bool)
    labels = np.full(seeds.shape, cv2.GC_BGD, np.uint8)
    labels[region] = cv2.GC_PR_BGD
    likely = region & ((diff > cfg.motion_weak) | (colour > cfg.colour_prob) | (prior > cfg.prior_probable))
    labels[likely] = cv2.GC_PR_FGD
    labels[(region & (diff > cfg.motion_strong) & (colour > 0.5 * cfg.colour_prob)) | seeds] = cv2.GC_FGD
    return keep_touching(grabcut(frame, labels, cfg.grabcut_iterations), seeds)


# ---------------------------------------------------------------------------------------
# Public API


def usable_hands(
    keypoints_cam: dict[str, np.ndarray], valid: dict[str, np.ndarray], T: int
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """side → ((T, 21, 3) keypoints, (T,) usable): a frame is usable when the hand is valid
    and its wrist is known and in front of the camera. Hands never usable are left out."""
    hands = {}
    for side, kp in keypoints_cam.items():
        kp = np.asarray(kp, float)
        if kp.shape != (T, 21, 3):
            raise ShapeError(f"keypoints_cam[{side!r}]", f"({T}, 21, 3)", kp.shape)
        ok = np.asarray(valid.get(side, np.zeros(T, bool)), bool)
        if ok.shape != (T,):
            raise ShapeError(f"valid[{side!r}]", f"({T},)", ok.shape)
        with np.errstate(invalid="ignore"):
            ok = ok & np.isfinite(kp[:, WRIST]).all(axis=1) & (kp[:, WRIST, 2] > 0)
        if ok.any():
            hands[side] = (kp, ok)
    return hands


def spatial_priors(
    shape: tuple[int, int],
    hands: dict[str, tuple[np.ndarray, np.ndarray]],
    K: np.ndarray,
    diffs: np.ndarray,
    cfg: BuiltinSegmenterSettings,
    frames: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(T, h, w) bool ``region`` (the arm corridors, where GrabCut may put the person) and
    ``wide`` (the corridors widened by half: outside them is surely the scene). With
    ``frames`` (T, h, w, 3) and ``forearm_colour``, a frame whose hand colour runs on to the
    border in another direction than the geometric one follows its pixels
    (:func:`forearm_exit_by_colour`)."""
    T = len(diffs)
    f = float(K[1, 1])
    moving = (diffs > cfg.motion_strong).sum(axis=0)
    region = np.zeros((T, *shape), bool)
    wide = np.zeros((T, *shape), bool)
    projected = {side: (project(kp, K), ok) for side, (kp, ok) in hands.items()}
    skin = None
    if frames is not None and cfg.forearm_colour:
        skin = episode_skin_table(frames, projected, hands, f, skin_bins(cfg))
    for side, (kp, ok) in hands.items():
        uv = projected[side][0]
        episode_entry = entry_point(side, uv[ok, WRIST], moving, shape, len(hands))
        # The border that moves most often is where the arm enters, unless it lies away
        # from the shoulder (on the kitchen clip it was the floor mat's parallax, or the
        # counter's edge as the head turned): then each frame's forearm direction decides,
        # for the whole episode or for the frames where the entry is off the shoulder's side.
        per_frame = not entry_on_shoulder_side(episode_entry, uv[ok, WRIST], kp[ok, WRIST], K, side, cfg)
        for t in np.flatnonzero(ok):
            off_side = per_frame or not entry_agrees(episode_entry, uv[t, WRIST],
                                                     shoulder_direction(kp[t, WRIST], K, side, cfg),
                                                     cfg.entry_max_angle_deg)  # fmt: skip
            exit_t = forearm_exit(uv[t], kp[t, WRIST], K, side, shape, cfg) if off_side else None
            entry = episode_entry if exit_t is None else exit_t
            if frames is not None and cfg.forearm_colour:
                entry = colour_entry(frames[t], side, t, projected, entry, kp[t, WRIST, 2], f, cfg, skin)
            region[t] |= corridor(shape, uv[t], kp[t, WRIST, 2], entry, f, cfg)
            wide[t] |= corridor(shape, uv[t], kp[t, WRIST, 2], entry, f, cfg, widen=1.5)
    return region, wide


def episode_skin_table(frames: np.ndarray, projected: dict[str, tuple[np.ndarray, np.ndarray]],
                       hands: dict[str, tuple[np.ndarray, np.ndarray]], f: float, bins: int) -> np.ndarray:  # fmt: skip
    """Lookup table bin → P(skin | colour) over the episode (:func:`colour_posterior`):
    every tracked hand's keypoint hull (:func:`hand_interior`) in every frame, against every 4th
    pixel more than ``SCENE_DISTANCE_M`` (at the wrist's depth) from all of that frame's wrists.
    All zero without a tracked hand."""
    person, scene = [], []
    for t in range(len(frames)):
        hull = np.zeros(frames.shape[1:3], bool)
        far = np.ones(frames.shape[1:3], np.uint8)
        for side, (uv, ok) in projected.items():
            if not ok[t]:
                continue
            hull |= hand_interior(keypoint_hull(hull.shape, uv[t]))
            clear_wrist(far, uv[t, WRIST], f, float(hands[side][0][t, WRIST, 2]))
        if not hull.any():
            continue
        index = colour_index(frames[t][None], bins)[0]
        person.append(index[hull])
        scene.append(index[far > 0][::4])
    if not person:
        return np.zeros(bins**3)
    p, q = np.concatenate(person), np.concatenate(scene)
    labels = np.concatenate([p, q])
    is_person = np.zeros(len(labels), bool)
    is_person[: len(p)] = True
    return colour_posterior(labels, is_person, ~is_person, bins)


def colour_entry(frame: np.ndarray, side: str, t: int, projected: dict[str, tuple[np.ndarray, np.ndarray]],
                 entry: np.ndarray, wrist_z: float, f: float, cfg: BuiltinSegmenterSettings,
                 skin: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """One frame's border point for ``side``'s corridor: ``entry`` (the geometric one) unless
    the hand's colour runs on to the border elsewhere (:func:`forearm_exit_by_colour`). The
    colour evidence is the larger of this frame's hand model and the episode's ``skin`` table
    (:func:`episode_skin_table`; a lit hand's forearm in shadow shares no colour with the
    hand, but the episode has seen shaded skin). The frame's other tracked hands, grown by a
    third of their size, are kept out of it: they share the hand's skin, and a strip toward
    them is not the forearm."""
    shape = frame.shape[:2]
    uv = projected[side][0][t]
    index = colour_index(frame[None], skin_bins(cfg))[0]
    posterior = hand_colour_posterior(index, keypoint_hull(shape, uv), uv[WRIST], f, wrist_z, skin_bins(cfg))
    if posterior is None:
        return entry
    if skin is not None:
        posterior = np.maximum(posterior, skin[index])
    for other, (other_uv, other_ok) in projected.items():
        if other == side or not other_ok[t]:
            continue
        hull = keypoint_hull(shape, other_uv[t]).astype(np.uint8)
        ys, xs = np.nonzero(hull)
        if len(ys):
            grow = max(3, int(round(max(np.ptp(ys), np.ptp(xs)) / 3)))
            disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * grow + 1, 2 * grow + 1))
            posterior[cv2.dilate(hull, disk) > 0] = 0.0
    by_colour = forearm_exit_by_colour(posterior, uv, wrist_z, entry, f, cfg)
    return entry if by_colour is None else by_colour


def prior_regions(prior: np.ndarray, cfg: BuiltinSegmenterSettings) -> tuple[np.ndarray, np.ndarray]:
    """(T, h, w) bool ``region`` and ``wide`` from the person prior: where it exceeds
    ``prior_region``, grown by ``region_grow`` (the prior is blurry and misses the dark or
    foreshortened parts of an arm next to what it finds), and twice that for ``wide``."""
    radius = max(1, round(cfg.region_grow * min(prior.shape[1:])))
    near = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    far = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (4 * radius + 1, 4 * radius + 1))
    found = (prior > cfg.prior_region).astype(np.uint8)
    region = np.stack([cv2.dilate(m, near) > 0 for m in found])
    wide = np.stack([cv2.dilate(m, far) > 0 for m in found])
    return region, wide


def prior_precision(prior: np.ndarray, bones: np.ndarray, region: np.ndarray, cfg: BuiltinSegmenterSettings) -> float:
    """Share of the prior's person pixels (> ``prior_probable``) that fall inside the arm
    corridors, over the frames with a drawn hand or arm: how far the prior agrees with the
    keypoints in this chunk. NaN when no frame has both."""
    tracked = bones.reshape(len(bones), -1).any(axis=1)
    found = prior[tracked] > cfg.prior_probable
    total = found.sum()
    return float((found & region[tracked]).sum() / total) if total else float("nan")


def attached_prior(prior: np.ndarray, bones: np.ndarray, cfg: BuiltinSegmenterSettings) -> np.ndarray:
    """(T, h, w) float32: the person prior ``prior`` kept only in its connected components
    above ``prior_probable`` that touch the frame's drawn hand or arm ``bones`` (T, h, w) and
    cover at most ``prior_attached_max_area`` of the frame; 0 elsewhere.

    For a chunk whose prior fails :func:`prior_precision` (it calls the scene a person: kitchen
    017's red tray and floor mat), the prior is still right next to the hand it found, where a
    shadowed forearm has neither the hand's colour nor motion. A component that large is the
    scene the prior merged with the arm (017 frame 12: 93 % of the frame), and propagation
    would carry it into the frames around."""
    out = np.zeros(prior.shape, np.float32)
    limit = cfg.prior_attached_max_area * prior.shape[1] * prior.shape[2]
    for t in np.flatnonzero(bones.reshape(len(bones), -1).any(axis=1)):
        found = prior[t] > cfg.prior_probable
        touch = found & bones[t]
        if not touch.any():
            continue
        _, labels, stats, _ = cv2.connectedComponentsWithStats(found.astype(np.uint8))
        keep = [k for k in np.unique(labels[touch]) if stats[k, cv2.CC_STAT_AREA] <= limit]
        if keep:
            kept = np.isin(labels, keep)
            out[t][kept] = prior[t][kept]
    return out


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


def warp_mask(mask: np.ndarray, flow: np.ndarray) -> np.ndarray:
    """``mask`` (of frame s) carried into frame t by the flow t → s ((h, w, 2), pixels):
    m_t(x) = m_s(x + flow(x))."""
    h, w = mask.shape
    grid = np.mgrid[0:h, 0:w].astype(np.float32)
    mx, my = grid[1] + flow[..., 0], grid[0] + flow[..., 1]
    return cv2.remap(mask.astype(np.float32), mx, my, cv2.INTER_LINEAR, borderValue=0) > 0.5


class _Carrier:
    """One step of mask propagation: a mask of frame ``previous`` carried into frame ``t`` by
    DIS optical flow and refined there by GrabCut (the carried mask eroded is certain, the
    mask itself probable, a band around it possible; moving pixels of the person's colour in
    the band probable too)."""

    def __init__(self, frames: np.ndarray, diffs: np.ndarray, colour: Callable[[int], np.ndarray],
                 cfg: BuiltinSegmenterSettings) -> None:  # fmt: skip
        self.frames, self.diffs, self.colour, self.cfg = frames, diffs, colour, cfg
        self._grey: dict[int, np.ndarray] = {}
        self.dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_FAST)
        radius = max(2, round(0.04 * min(frames.shape[1:3])))
        self.band = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
        self.core = np.ones((5, 5), np.uint8)

    def grey(self, t: int) -> np.ndarray:
        if t not in self._grey:
            self._grey[t] = cv2.cvtColor(self.frames[t], cv2.COLOR_RGB2GRAY)
        return self._grey[t]

    def __call__(self, carried: np.ndarray, previous: int, t: int) -> np.ndarray:
        cfg = self.cfg
        flow = self.dis.calc(self.grey(t), self.grey(previous), None)
        predicted = warp_mask(carried, flow).astype(np.uint8)
        certain = cv2.erode(predicted, self.core) > 0
        if not certain.any():
            return np.zeros_like(carried)
        labels = np.full(predicted.shape, cv2.GC_BGD, np.uint8)
        labels[cv2.dilate(predicted, self.band) > 0] = cv2.GC_PR_BGD
        labels[(predicted > 0) | ((labels == cv2.GC_PR_BGD) & (self.colour(t) > cfg.colour_prob) & (self.diffs[t] > cfg.motion_weak))] = cv2.GC_PR_FGD
        labels[certain] = cv2.GC_FGD
        return keep_touching(grabcut(self.frames[t], labels, cfg.grabcut_iterations), certain)


def _carry(out: np.ndarray, start: Callable[[int], np.ndarray | None], into: np.ndarray, limit: int, step: _Carrier) -> None:
    """Forward and backward over the frames: where ``start(t)`` gives a mask the chain
    restarts from it; through the frames ``into`` marks it is carried (``step``) for at most
    ``limit`` frames and united into ``out``; any other frame ends the chain."""
    T = len(out)
    for order in (range(T), range(T - 1, -1, -1)):
        carried, age, previous = None, 0, 0
        for t in order:
            begin = start(t)
            if begin is not None:
                carried, age, previous = begin, 0, t
                continue
            if not into[t] or carried is None or not carried.any() or age >= limit:
                carried = None
                continue
            mask = step(carried, previous, t)
            out[t] |= mask
            carried, age, previous = mask, age + 1, t


def propagate_masks(frames: np.ndarray, masks: np.ndarray, seeded: np.ndarray, diffs: np.ndarray, colour: Callable[[int], np.ndarray],
                    cfg: BuiltinSegmenterSettings, hand_bones: dict[str, np.ndarray] | None = None) -> np.ndarray:  # fmt: skip
    """Masks carried by optical flow, one frame at a time, each step refined by GrabCut
    (:class:`_Carrier`); forward and backward results are united. A hand the landmarker loses
    keeps its arm masked:

    - into the frames without seeds (no tracked hand, no trusted prior), the whole mask of the
      nearest seeded frame, for at most ``propagate_frames`` frames;
    - into the frames where one hand is lost while another is still tracked, that hand's own
      mask (the components touching its bones ``hand_bones[side]``, (T, h, w) bool) from the
      nearest frame that tracks it, for at most ``lost_hand_carry_frames``. Without this a hand
      resting still while the landmarker finds only the other one (kitchen clip 012, 013, 018)
      stays in the frame, and the fill copies it from there into the frames where it is masked.
      Such a hand rests: on the kitchen clip it is up to 24 frames from the nearest frame that
      tracks it, hence the longer limit. A carried mask the frame does not support still dies
      away, since each step keeps only its eroded core certain.

    ``colour``: t → (h, w) colour posterior of frame t (looked up per frame: the whole
    chunk's would be T × h × w float64); ``seeded``: (T,) frames segmented from seeds."""
    T = len(frames)
    if max(cfg.propagate_frames, cfg.lost_hand_carry_frames) <= 0 or not seeded.any():
        return masks
    out = masks.copy()
    step = _Carrier(frames, diffs, colour, cfg)
    if cfg.propagate_frames > 0 and not seeded.all():
        _carry(out, lambda t: masks[t] if seeded[t] else None, ~seeded, cfg.propagate_frames, step)
    tracked = {side: b.reshape(T, -1).any(axis=1) for side, b in (hand_bones or {}).items()}
    hands_tracked = sum(tracked.values(), np.zeros(T, int))  # per frame
    for side, bones in (hand_bones or {}).items():
        found = tracked[side]
        lost = ~found & (hands_tracked > found)  # this hand lost, another one tracked
        if cfg.lost_hand_carry_frames > 0 and found.any() and lost.any():
            _carry(out, lambda t, bones=bones, found=found: keep_touching(masks[t], bones[t]) if found[t] else None,
                   lost, cfg.lost_hand_carry_frames, step)  # fmt: skip
    return out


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


# A recorded arm point nearer the camera plane than this is cut off its bone. A bone point
# at depth z and lateral offset d reaches the image only if d ≲ z + r (r the arm radius), so
# at 5 cm it would have to pass the lens within about 10 cm: the arm at the face. Cutting
# there keeps projected coordinates within what OpenCV draws (|u| < 2^15).
ARM_NEAR_PLANE_M = 0.05


def clip_to_near_plane(a: np.ndarray, b: np.ndarray, near: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The part of the camera-frame segment a–b with z ≥ ``near`` (None when there is none).
    On a head-mounted camera the shoulder is often level with or behind the lens
    (z ≤ 0): the upper arm's visible part is then the stretch from where the bone crosses
    the near plane to the elbow, not nothing."""
    za, zb = float(a[2]), float(b[2])
    if za < near and zb < near:
        return None
    if za < near:
        a = a + (near - za) / (zb - za) * (b - a)
    elif zb < near:
        b = b + (near - zb) / (za - zb) * (a - b)
    return a, b


def clip_segment_to_box(p: np.ndarray, q: np.ndarray, low: np.ndarray, high: np.ndarray) -> tuple[float, float] | None:
    """Liang–Barsky: the parameters (s0, s1) ⊂ [0, 1] of the part of the 2-D segment
    p + s (q − p) inside the box [low, high], or None where it misses the box."""
    s0, s1 = 0.0, 1.0
    d = q - p
    for axis in range(2):
        for num, den in ((p[axis] - low[axis], -d[axis]), (high[axis] - p[axis], d[axis])):
            if den == 0:
                if num < 0:
                    return None
                continue
            s = num / den
            if den < 0:
                s0 = max(s0, s)
            else:
                s1 = min(s1, s)
    return (s0, s1) if s0 <= s1 else None


def draw_tapered_bone(canvas: np.ndarray, a: np.ndarray, b: np.ndarray, K: np.ndarray, radius_m: float,
                      radius_b_m: float | None = None) -> None:  # fmt: skip
    """Draw (in place, value 1) the image of a camera-frame bone a–b swept by a sphere of
    ``radius_m`` (at b ``radius_b_m`` when given, the radius varying linearly in the image):
    both ends in front of ``ARM_NEAR_PLANE_M`` (:func:`clip_to_near_plane`).

    Along the projected segment, inverse depth is linear in the image parameter, so the
    projected radius f r / z is too: the bone is a tapered capsule, the quad between the two
    end discs of radii f r / z_a and f r / z_b. A bone reaching towards the camera widens to
    the image border, as the sleeve does, instead of one width at its mean depth."""
    h, w = canvas.shape
    f = float(K[1, 1])
    ua, ub = project(np.stack([a, b]), K)
    ra, rb = f * radius_m / float(a[2]), f * (radius_m if radius_b_m is None else radius_b_m) / float(b[2])
    # Cut the centre line to the image grown by the larger radius: nothing beyond can touch
    # the image, and what is left has coordinates OpenCV can draw.
    margin = max(ra, rb) + 2.0
    span = clip_segment_to_box(ua, ub, np.array([-margin, -margin]), np.array([w + margin, h + margin]))
    if span is None:
        return
    (s0, s1), d = span, ub - ua
    p, q = ua + s0 * d, ua + s1 * d
    rp, rq = ra + s0 * (rb - ra), ra + s1 * (rb - ra)
    for centre, r in ((p, rp), (q, rq)):
        cv2.circle(canvas, (int(round(centre[0])), int(round(centre[1]))), max(1, int(round(r))), 1, -1)
    length = float(np.hypot(*(q - p)))
    if length > 1e-6:
        n = np.array([-(q - p)[1], (q - p)[0]]) / length
        quad = np.stack([p + rp * n, q + rq * n, q - rq * n, p - rp * n])
        cv2.fillConvexPoly(canvas, np.round(quad).astype(np.int32), 1)


def draw_arms(shape: tuple[int, int], chain: np.ndarray, K: np.ndarray, radius_m: float,
              last_radius_m: float | None = None) -> np.ndarray:  # fmt: skip
    """(h, w) bool: one frame's arm chain (k, 3) (e.g. shoulder, elbow, wrist in the camera
    frame) drawn as bones of ``radius_m`` in perspective (:func:`draw_tapered_bone`), the last
    one narrowing to ``last_radius_m`` at its end when given; the part of a bone behind
    :data:`ARM_NEAR_PLANE_M` is cut off (:func:`clip_to_near_plane`)."""
    canvas = np.zeros(shape, np.uint8)
    chain = np.asarray(chain, float)
    last = len(chain) - 2
    for k, (a, b) in enumerate(zip(chain[:-1], chain[1:])):
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            continue
        end = last_radius_m if k == last and last_radius_m is not None else radius_m
        clipped = clip_to_near_plane(a, b, ARM_NEAR_PLANE_M)
        if clipped is not None:
            # the radius at a clipped end: linear along the bone, as the cut is
            ca, cb = clipped
            span = float(np.linalg.norm(b - a)) or 1.0
            r_a = radius_m + (end - radius_m) * float(np.linalg.norm(ca - a)) / span
            r_b = radius_m + (end - radius_m) * float(np.linalg.norm(cb - a)) / span
            draw_tapered_bone(canvas, ca, cb, K, r_a, r_b)
    return canvas.astype(bool)


def person_prior_maps(frames: np.ndarray) -> np.ndarray:
    """(T, h, w) float32 P(person) of each frame (:class:`PersonPrior`)."""
    from ego2robot.visual.person_prior import PersonPrior

    with PersonPrior() as prior:
        return np.stack([prior(f) for f in frames]) if len(frames) else np.zeros(frames.shape[:3], np.float32)


def segment_arms(
    frames: np.ndarray,
    keypoints_cam: dict[str, np.ndarray],
    valid: dict[str, np.ndarray],
    K: np.ndarray,
    settings: dict | None = None,
    arm_joints: dict[str, np.ndarray] | None = None,
    envelope_settings: Any = None,
) -> np.ndarray:
    """frames (T,H,W,3) uint8 RGB; keypoints_cam[hand] (T,21,3) float metres in the OpenCV
    camera frame (x right, y down, z forward), NaN where missing; valid[hand] (T,) bool; K 3x3
    pixel intrinsics; ``arm_joints[hand]`` (T, k, 3), when the source records the arm (e.g.
    EgoDex's shoulder, elbow and wrist), drawn as certain person, and with
    ``envelope_settings`` (:class:`~ego2robot.visual.person_envelope.EnvelopeSettings`) the
    corridors, the prior and the masks kept where the skeleton allows the person. Returns
    (T,H,W) bool raw masks (before A.4 post-processing).

    Frames without a tracked hand get the mask of the nearest tracked one carried by optical
    flow (``propagate_frames``), a hand lost while another is tracked its own mask the same
    way (``lost_hand_carry_frames``, :func:`propagate_masks`), and, where the person prior
    agrees with the keypoints in the chunk (``prior_min_precision``), its confident pixels seed
    GrabCut in every frame: every arm of the person, not only the tracked ones, as A.4's
    "person" prompt. Where it does not agree, only its components touching a hand are kept
    (``prior_attached``, :func:`attached_prior`). A chunk without
    any tracked hand or recorded arm gets empty masks."""
    cfg = resolve_settings(settings)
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
        log.debug("person prior: %.2f of it inside the arm corridors, %s", precision,
                  "used" if trusted else "used where it touches a hand" if prior.any() else "not used")  # fmt: skip
    envelope = None
    if envelope_settings is not None and envelope_settings.enabled:
        from ego2robot.visual.person_envelope import episode_allowed

        # With a recorded arm, GrabCut and the prior stay inside its envelope: the prior's
        # skin-coloured table lies outside (ego2robot.visual.person_envelope). The grip guard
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
