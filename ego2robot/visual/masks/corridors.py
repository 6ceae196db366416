"""Arm corridors: where, in each frame, the person's arm can be (step 3 of the built-in segmenter).

Where the arm leaves the image is estimated per episode and hand: the border pixels on that
hand's side that move most often (:func:`entry_point`), checked against the direction of that
side's shoulder (:func:`shoulder_direction`); a frame whose entry is off the shoulder's side
uses its own forearm direction (:func:`forearm_exit`), and with ``forearm_colour`` the hand's
colour running on to the border (:func:`colour_entry`). Each frame, a tapered polygon from the
wrist (about the forearm's radius) to that entry point (a fraction of the image size),
together with the hull of the keypoints, bounds where the person can be (:func:`corridor`,
:func:`spatial_priors`).
"""

from __future__ import annotations

import cv2
import numpy as np

from ego2robot.geometry.camera import project
from ego2robot.visual.masks.colour import colour_index, colour_posterior
from ego2robot.visual.masks.settings import BuiltinSegmenterSettings
from ego2robot.visual.masks.skeleton import MIDDLE_MCP, WRIST, keypoint_hull, pixel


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


def entry_on_shoulder_side(
    entry: np.ndarray,
    wrists_uv: np.ndarray,
    wrists: np.ndarray,
    K: np.ndarray,
    side: str,
    cfg: BuiltinSegmenterSettings,
) -> bool:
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


def forearm_exit(
    uv: np.ndarray,
    wrist: np.ndarray,
    K: np.ndarray,
    side: str,
    shape: tuple[int, int],
    cfg: BuiltinSegmenterSettings,
    min_axis_px: float = 3.0,
) -> np.ndarray | None:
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
SCENE_DISTANCE_M = (
    0.2  # pixels farther than this from every wrist (at its depth) stand for the scene in the skin models
)


def skin_bins(cfg: BuiltinSegmenterSettings) -> int:
    """Bins per channel of the skin models: half the episode model's (a hand has few pixels)."""
    return max(cfg.colour_bins // 2, 4)


def hand_interior(hull: np.ndarray) -> np.ndarray:
    """``hull`` eroded by a pixel: the hand's own colour, away from its edge."""
    return cv2.erode(hull.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0


def clear_wrist(far: np.ndarray, wrist_uv: np.ndarray, f: float, wrist_z: float) -> None:
    """Zero, in place, the disk of ``SCENE_DISTANCE_M`` around a wrist pixel in ``far``."""
    cv2.circle(far, pixel(wrist_uv, far.shape), int(round(max(f * SCENE_DISTANCE_M / wrist_z, 4.0))), 0, -1)


def hand_colour_posterior(
    index: np.ndarray, hull: np.ndarray, wrist_uv: np.ndarray, f: float, wrist_z: float, bins: int
) -> np.ndarray | None:
    """(h, w) float P(the hand's colour | pixel colour) in one frame, given its pixels' colour
    bins ``index`` (:func:`~ego2robot.visual.masks.colour.colour_index` at ``bins``): a colour
    model (:func:`~ego2robot.visual.masks.colour.colour_posterior`) of the pixels inside the
    hand's keypoint ``hull`` (:func:`hand_interior`) against the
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
    means = [
        values[part][inside[part]].mean()
        for part in np.array_split(np.arange(n_along), STRIP_PARTS)
        if inside[part].any()
    ]
    return float(min(means))


def forearm_exit_by_colour(
    posterior: np.ndarray, uv: np.ndarray, wrist_z: float, entry: np.ndarray, f: float, cfg: BuiltinSegmenterSettings
) -> np.ndarray | None:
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
            off_side = per_frame or not entry_agrees(
                episode_entry, uv[t, WRIST], shoulder_direction(kp[t, WRIST], K, side, cfg), cfg.entry_max_angle_deg
            )
            exit_t = forearm_exit(uv[t], kp[t, WRIST], K, side, shape, cfg) if off_side else None
            entry = episode_entry if exit_t is None else exit_t
            if frames is not None and cfg.forearm_colour:
                entry = colour_entry(frames[t], side, t, projected, entry, kp[t, WRIST, 2], f, cfg, skin)
            region[t] |= corridor(shape, uv[t], kp[t, WRIST, 2], entry, f, cfg)
            wide[t] |= corridor(shape, uv[t], kp[t, WRIST, 2], entry, f, cfg, widen=1.5)
    return region, wide


def episode_skin_table(
    frames: np.ndarray,
    projected: dict[str, tuple[np.ndarray, np.ndarray]],
    hands: dict[str, tuple[np.ndarray, np.ndarray]],
    f: float,
    bins: int,
) -> np.ndarray:
    """Lookup table bin → P(skin | colour) over the episode (:func:`~ego2robot.visual.masks.colour.colour_posterior`):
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


def colour_entry(
    frame: np.ndarray,
    side: str,
    t: int,
    projected: dict[str, tuple[np.ndarray, np.ndarray]],
    entry: np.ndarray,
    wrist_z: float,
    f: float,
    cfg: BuiltinSegmenterSettings,
    skin: np.ndarray | None = None,
) -> np.ndarray:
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
