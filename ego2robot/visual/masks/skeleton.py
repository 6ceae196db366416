"""The person for certain, from the skeleton: hand bones and recorded arm chains drawn in perspective.

Step 1 of the built-in segmenter (:mod:`ego2robot.visual.masks.segmenter`): the 21 keypoints
of each valid hand are projected with ``K`` (OpenCV camera frame → pixels) and drawn as bones
whose width follows the depth (:func:`draw_bones`); a source's recorded arm (shoulder, elbow,
wrist) is drawn as tapered capsules (:func:`draw_arms`). Also the hands a chunk can use
(:func:`usable_hands`) and the hull of a frame's projected keypoints (:func:`keypoint_hull`).
"""

from __future__ import annotations

import cv2
import numpy as np

from ego2robot.errors import ShapeError
from ego2robot.geometry.camera import project

# OpenPose/MANO hand skeleton: (parent, child) keypoint indices.
BONES: tuple[tuple[int, int], ...] = (
    (0, 1),
    (1, 2),
    (2, 3),
    (3, 4),
    (0, 5),
    (5, 6),
    (6, 7),
    (7, 8),
    (0, 9),
    (9, 10),
    (10, 11),
    (11, 12),
    (0, 13),
    (13, 14),
    (14, 15),
    (15, 16),
    (0, 17),
    (17, 18),
    (18, 19),
    (19, 20),
    (5, 9),
    (9, 13),
    (13, 17),
)
WRIST = 0
MIDDLE_MCP = 9  # the middle finger's knuckle: wrist → knuckle is the hand's axis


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
        a, b = pixel(uv[i], shape), pixel(uv[j], shape)
        cv2.line(canvas, a, b, 1, thickness)
    return canvas.astype(bool)


def pixel(uv: np.ndarray, shape: tuple[int, int]) -> tuple[int, int]:
    """Integer pixel of a point, clamped to a generous margin so OpenCV can draw it."""
    limit = 4 * max(shape)
    return int(np.clip(round(uv[0]), -limit, limit)), int(np.clip(round(uv[1]), -limit, limit))


def keypoint_hull(shape: tuple[int, int], uv: np.ndarray) -> np.ndarray:
    """(h, w) bool: the convex hull of one frame's projected keypoints ``uv`` (21, 2) (empty
    with fewer than three known)."""
    hull = np.zeros(shape, np.uint8)
    good = np.isfinite(uv).all(axis=1)
    if good.sum() >= 3:
        cv2.fillConvexPoly(hull, cv2.convexHull(np.round(uv[good]).astype(np.int32)), 1)
    return hull > 0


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


def draw_tapered_bone(
    canvas: np.ndarray, a: np.ndarray, b: np.ndarray, K: np.ndarray, radius_m: float, radius_b_m: float | None = None
) -> None:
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


def draw_arms(
    shape: tuple[int, int], chain: np.ndarray, K: np.ndarray, radius_m: float, last_radius_m: float | None = None
) -> np.ndarray:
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
