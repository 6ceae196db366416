"""Person removal against a recorded arm skeleton (EgoDex's mocap): arrays in, figures out.

The recorded skeleton is drawn through the camera as bones: per side the arm chain
(shoulder, upper arm at the shoulder joint, elbow, wrist; camera frame) and the 21 hand
keypoints. EgoDex's projection is not exact (apple/ml-egodex#9: its hands project 1.1–1.4 ×
the size of the hands in the picture, docs/path-b.md), so before anything is measured each
recorded hand is *calibrated* to the image: the 2D similarity without rotation,
u ↦ s (u − ā) + b̄ (ā, b̄ the centroids of the recorded and the landmarker's joints past the
wrist, s the ratio of their sizes sqrt(Σ ‖b − b̄‖² / Σ ‖a − ā‖²); the map of
:mod:`ego2robot.visual.masks.hand_calibration`), applied as the pixel map A (K' = A K) to the
hand's bones, and its translation alone (the map that takes the recorded wrist where the
calibrated hand puts it) to the arm's. Figures per frame:

- **arm recall**: the share of samples along the arm's bones (upper arm, forearm, wrist to
  the four knuckles) inside the image that the person mask covers;
- **precision**: the share of the mask's pixels within ``ARM_RADIUS_M`` of an arm bone or
  ``FINGER_RADIUS_M`` of a hand bone, each at its own depth (capsules drawn in perspective);
- **arm left**: the share of the same bone samples, and of the hand's, whose colour in the
  inpainted frame stays within ``SAME_COLOUR`` (mean absolute RGB difference) of the
  original *and* nearer to it than to the scene around the fill (:func:`ring_background`):
  arm pixels the fill kept, or copied back from a frame where the arm also was. Without the
  second condition a fill that rightly shows a light table under a light forearm counts as
  arm left; ``arm_left_plain`` counts by the first alone;
- **object kept**: the share of the pixels near the grip point — within ``GRIP_RADIUS_M`` of
  the TCP, ½ (thumb tip + 0.7 index tip + 0.3 middle tip) — that lie outside the person as
  precision draws it (the same capsules: what the hand holds or touches), and that the fill
  leaves untouched.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ego2robot.geometry.camera import project
from ego2robot.visual.masks.skeleton import ARM_NEAR_PLANE_M, BONES, clip_to_near_plane, draw_tapered_bone

ARM_RADIUS_M = 0.08  # precision: mask pixels this close to an arm bone are the arm (a forearm is ~4 cm, a sleeve more)
FINGER_RADIUS_M = 0.03  # ... and this close to a hand bone
GRIP_RADIUS_M = 0.06  # object kept: what lies this close to the grip point is what the hand holds or touches
SAME_COLOUR = 12.0  # arm left: mean |ΔRGB| at or below this is the same colour (compression noise is ~3)
SAMPLE_STEP_PX = 3.0
KNUCKLES = (5, 9, 13, 17)


def bone_samples(
    chain_cam: np.ndarray,
    pairs: tuple[tuple[int, int], ...],
    K: np.ndarray,
    size: tuple[int, int],
    step_px: float = SAMPLE_STEP_PX,
) -> np.ndarray:
    """(N, 2) pixels every ``step_px`` along the projected bones ``pairs`` of the camera-frame
    points ``chain_cam`` (k, 3), the parts in front of the near plane and inside the
    ``size`` = (width, height) image."""
    width, height = size
    out = []
    for i, j in pairs:
        a, b = chain_cam[i], chain_cam[j]
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            continue
        clipped = clip_to_near_plane(a, b, ARM_NEAR_PLANE_M)
        if clipped is None:
            continue
        a, b = clipped
        n = 2
        uv = project(np.stack([a, b]), K)
        n = max(2, int(np.linalg.norm(uv[1] - uv[0]) / step_px) + 1)
        # inverse depth is linear along the image segment: sample in 3D by it
        s = np.linspace(0.0, 1.0, n)
        w = s / b[2] / ((1 - s) / a[2] + s / b[2])
        points = project(a[None] + w[:, None] * (b - a)[None], K)
        out.append(points)
    if not out:
        return np.empty((0, 2))
    points = np.concatenate(out)
    inside = (points[:, 0] >= 0) & (points[:, 0] < width) & (points[:, 1] >= 0) & (points[:, 1] < height)
    return points[inside]


def capsules(
    shape: tuple[int, int], chain_cam: np.ndarray, pairs: tuple[tuple[int, int], ...], K: np.ndarray, radius_m: float
) -> np.ndarray:
    """(H, W) bool: the bones ``pairs`` of ``chain_cam`` swept by a sphere of ``radius_m``
    (:func:`~ego2robot.visual.masks.skeleton.draw_tapered_bone`)."""
    canvas = np.zeros(shape, np.uint8)
    for i, j in pairs:
        a, b = chain_cam[i], chain_cam[j]
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            continue
        clipped = clip_to_near_plane(a, b, ARM_NEAR_PLANE_M)
        if clipped is not None:
            draw_tapered_bone(canvas, *clipped, K, radius_m)
    return canvas.astype(bool)


def disc(shape: tuple[int, int], centre_cam: np.ndarray, K: np.ndarray, radius_m: float) -> np.ndarray:
    """(H, W) bool: the image of a sphere of ``radius_m`` about ``centre_cam`` (a disc of
    radius f r / z)."""
    import cv2

    canvas = np.zeros(shape, np.uint8)
    if np.isfinite(centre_cam).all() and centre_cam[2] > ARM_NEAR_PLANE_M:
        u, v = project(centre_cam, K)
        r = float(K[1, 1]) * radius_m / float(centre_cam[2])
        if -r <= u < shape[1] + r and -r <= v < shape[0] + r:
            cv2.circle(canvas, (int(round(u)), int(round(v))), max(1, int(round(r))), 1, -1)
    return canvas.astype(bool)


ARM_BONES = ((1, 2), (2, 3))  # arm chain (shoulder, upper arm, elbow, wrist): upper arm, forearm
ARM_TO_KNUCKLES = tuple((0, k) for k in KNUCKLES)  # in hand keypoints: the wrist to each knuckle


@dataclass
class FrameFigures:
    """One side in one frame (counts, so that episodes pool them)."""

    samples: int = 0  # arm-bone samples in the image
    covered: int = 0  # ... inside the mask
    bone_samples: int = 0  # arm and hand bone samples compared for colour
    same_colour: int = 0  # ... whose inpainted colour is the original's, not the scene's around
    same_colour_plain: int = 0  # ... within SAME_COLOUR of the original, whatever the scene
    grip_pixels: int = 0  # near the grip point, not hand, not forearm
    grip_kept: int = 0  # ... left untouched by the fill


def ring_background(
    frame: np.ndarray, region: np.ndarray, inner_px: int = 3, outer_px: int = 12, window_px: int = 61
) -> np.ndarray:
    """(H, W, 3) float: at every pixel the mean colour of the scene just outside the fill
    region (the ring ``inner_px``–``outer_px`` from it) within ``window_px`` around; NaN
    where no ring pixel is that near."""
    import cv2

    def grow(r: int) -> np.ndarray:
        return cv2.dilate(region.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))

    ring = ((grow(outer_px) > 0) & ~(grow(inner_px) > 0)).astype(np.float32)
    weight = cv2.boxFilter(ring, -1, (window_px, window_px), normalize=False)
    colour = cv2.boxFilter(frame.astype(np.float32) * ring[..., None], -1, (window_px, window_px), normalize=False)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(weight[..., None] > 0, colour / weight[..., None], np.nan)


def side_figures(
    frame: np.ndarray,
    inpainted: np.ndarray,
    mask: np.ndarray,
    region: np.ndarray,
    hand_cam: np.ndarray,
    arm_cam: np.ndarray | None,
    K_hand: np.ndarray,
    K_arm: np.ndarray,
    grasping: bool,
    person: np.ndarray,
    background: np.ndarray | None = None,
) -> FrameFigures:
    """The counts of the module docstring for one recorded side in one frame: ``hand_cam``
    (21, 3) and ``arm_cam`` (k, 3, shoulder → wrist; None without one) camera-frame,
    projected through ``K_hand`` and ``K_arm`` (the calibrated intrinsics); ``mask`` the person
    mask, ``region`` the fill region, ``grasping`` whether the grip counts in this frame,
    ``person`` the frame's :func:`arm_region` (every side's capsules), ``background`` its
    :func:`ring_background` (None: the plain threshold only)."""
    height, width = mask.shape
    size = (width, height)
    out = FrameFigures()
    arm_points = []
    if arm_cam is not None and len(arm_cam) >= 4:
        arm_points.append(bone_samples(arm_cam, ARM_BONES, K_arm, size))
    arm_points.append(bone_samples(hand_cam, ARM_TO_KNUCKLES, K_hand, size))
    points = np.concatenate(arm_points)
    if len(points):
        ij = np.floor(points).astype(int)
        out.samples = len(ij)
        out.covered = int(mask[ij[:, 1], ij[:, 0]].sum())
    bone_points = np.concatenate([points, bone_samples(hand_cam, BONES, K_hand, size)])
    if len(bone_points):
        ij = np.floor(bone_points).astype(int)
        filled = inpainted[ij[:, 1], ij[:, 0]].astype(float)
        difference = np.abs(filled - frame[ij[:, 1], ij[:, 0]].astype(float)).mean(axis=1)
        same = difference <= SAME_COLOUR
        out.bone_samples = len(ij)
        out.same_colour_plain = int(same.sum())
        if background is not None:
            scene = np.abs(filled - background[ij[:, 1], ij[:, 0]]).mean(axis=1)
            same &= ~(scene <= difference)  # NaN (no scene near) keeps the plain verdict
        out.same_colour = int(same.sum())
    if grasping:
        tcp = 0.5 * (hand_cam[4] + 0.7 * hand_cam[8] + 0.3 * hand_cam[12])
        near = disc(mask.shape, tcp, K_hand, GRIP_RADIUS_M) & ~person
        out.grip_pixels = int(near.sum())
        out.grip_kept = int((near & ~region).sum())
    return out


def arm_region(
    shape: tuple[int, int], hands: list[tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]]
) -> np.ndarray:
    """(H, W) bool: where the recorded person is, for precision — every side's arm bones
    within ``ARM_RADIUS_M`` and hand bones within ``FINGER_RADIUS_M``; ``hands`` holds per
    side (hand_cam, arm_cam or None, K_hand, K_arm)."""
    out = np.zeros(shape, bool)
    for hand_cam, arm_cam, K_hand, K_arm in hands:
        if arm_cam is not None and len(arm_cam) >= 4:
            out |= capsules(shape, arm_cam, ARM_BONES, K_arm, ARM_RADIUS_M)
        out |= capsules(shape, hand_cam, BONES, K_hand, FINGER_RADIUS_M)
    return out
