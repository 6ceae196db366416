"""Camera motion of an egocentric video without extrinsics (Path B), from the background.

Frame-to-frame: corners outside the person masks (dilated) are tracked by pyramidal
Lucas–Kanade, and the essential matrix E (RANSAC, through K) gives the relative rotation R
and the translation's direction (``cv2.recoverPose``). When the tracks hardly show parallax
— the head mostly turns — E is ill-conditioned; then the homography H of the tracks gives
the rotation, R ≈ K⁻¹ H K (made orthonormal), and the step's translation is zero.

Metric scale: E fixes the translation only up to scale. The hands give it: the background
right next to the wrist in the image is what the hand touches, so its triangulated depth
(with a unit baseline) and the hand's metric depth fix the step's length:
s = z_wrist / median(z_background near the wrist). Steps without a usable hand get the
median scale of the others.

Poses are chained into T_world_cam with the first frame as the world (OpenCV axes).

Translation: E from consecutive frames is hopeless when the head translates a few
millimetres per frame (under a pixel of parallax), so the rotations come from consecutive
frames and the translation from pairs ``baseline_frames`` apart with the rotation known
(:func:`translation_known_rotation`), chained and smoothed (Savitzky–Golay).

Limits (measured on the synthetic source, 15 fps, ±2 cm head drift, 8 s): rotations within
0.64° median (1.1° worst); translation error 2.0 cm median against 2.6 cm for assuming no
translation — the direction comes out right (cosine 0.5–0.97) but the length short by
2×, because the background next to the wrist lies behind the hand, not at its depth.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import cv2
import numpy as np

from ego2robot.errors import ShapeError


def _orthonormal(R: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(R)
    out = u @ vt
    return out if np.linalg.det(out) > 0 else -out


def _tracks(
    gray_a: np.ndarray, gray_b: np.ndarray, allowed: np.ndarray, max_corners: int
) -> tuple[np.ndarray, np.ndarray]:
    """Corners of ``gray_a`` inside ``allowed`` tracked into ``gray_b`` (pyramidal LK), kept
    where tracking back lands within half a pixel of the start. The corner threshold is a
    thousandth of the strongest corner's: a plain wall and table give too few corners at a
    hundredth once a textured object is in view (13 on some EgoDex frames, against 500 asked)."""
    points = cv2.goodFeaturesToTrack(gray_a, max_corners, 0.001, 7, mask=allowed.astype(np.uint8))
    if points is None:
        return np.empty((0, 2)), np.empty((0, 2))
    moved, status, _ = cv2.calcOpticalFlowPyrLK(gray_a, gray_b, points, None, maxLevel=3)
    back, status_back, _ = cv2.calcOpticalFlowPyrLK(gray_b, gray_a, moved, None, maxLevel=3)
    ok = (status[:, 0] == 1) & (status_back[:, 0] == 1) & (np.linalg.norm(back - points, axis=2)[:, 0] < 0.5)
    return points[ok, 0].astype(np.float64), moved[ok, 0].astype(np.float64)


def rotation_angle_deg(R: np.ndarray) -> float:
    """The angle of a rotation matrix, degrees."""
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))))


def relative_motion(
    gray_a: np.ndarray,
    gray_b: np.ndarray,
    allowed: np.ndarray,
    K: np.ndarray,
    min_parallax_px: float = 1.0,
    max_corners: int = 500,
    max_disagreement_deg: float = 5.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(R, t_unit, inlier points in a, in b) with x_b ~ K (R X_a + t): camera a → camera b.

    The essential matrix's rotation is kept only where it agrees with the homography's
    within ``max_disagreement_deg``: between consecutive frames a head camera's baseline is
    millimetres, E is nearly degenerate, and ``cv2.recoverPose`` then picks the twisted
    solution (the true one turned 180° about the baseline) for some pairs — on real EgoDex
    video, a 180° flip every few dozen frames, while K⁻¹HK stays within a fraction of a degree
    (docs/path-b.md, "Camera motion on EgoDex")."""
    a, b = _tracks(gray_a, gray_b, allowed, max_corners)
    if len(a) < 12:
        return np.eye(3), np.zeros(3), a, b
    H, inliers = cv2.findHomography(a, b, cv2.RANSAC, 1.0)
    R_h = _orthonormal(np.linalg.inv(K) @ H @ K) if H is not None else np.eye(3)
    # parallax left after undoing the rotation: the translation's only evidence
    rays = np.c_[a, np.ones(len(a))] @ np.linalg.inv(K).T @ R_h.T
    predicted = (rays[:, :2] / rays[:, 2:]) * np.diag(K)[:2] + K[:2, 2]
    if np.median(np.linalg.norm(predicted - b, axis=1)) < min_parallax_px:
        keep = inliers[:, 0] > 0 if inliers is not None else np.ones(len(a), bool)
        return R_h, np.zeros(3), a[keep], b[keep]
    E, mask = cv2.findEssentialMat(a, b, K, cv2.RANSAC, 0.999, 1.0)
    if E is None or E.shape != (3, 3):
        return R_h, np.zeros(3), a, b
    _, R, t, mask = cv2.recoverPose(E, a, b, K, mask=mask)
    if rotation_angle_deg(R @ R_h.T) > max_disagreement_deg:
        keep = inliers[:, 0] > 0 if inliers is not None else np.ones(len(a), bool)
        return R_h, np.zeros(3), a[keep], b[keep]
    keep = mask[:, 0] > 0
    return R, t[:, 0], a[keep], b[keep]


def _step_scale(
    R: np.ndarray,
    t: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    K: np.ndarray,
    wrist_cam: np.ndarray | None,
    radius_px: float,
) -> float | None:
    """Metric length of a unit-baseline step from the background next to the wrist."""
    if wrist_cam is None or not np.isfinite(wrist_cam).all() or not np.any(t) or len(a) < 8:
        return None
    P0 = K @ np.c_[np.eye(3), np.zeros(3)]
    P1 = K @ np.c_[R, t]
    X = cv2.triangulatePoints(P0, P1, a.T, b.T)
    depth = X[2] / X[3]
    wrist_px = K @ wrist_cam
    wrist_px = wrist_px[:2] / wrist_px[2]
    near = (np.linalg.norm(a - wrist_px, axis=1) < radius_px) & (depth > 0)
    if near.sum() < 3:
        return None
    return float(wrist_cam[2] / np.median(depth[near]))


def translation_known_rotation(
    x1: np.ndarray, x2: np.ndarray, R: np.ndarray, threshold: float, rng: np.random.Generator, iterations: int = 200
) -> tuple[np.ndarray, np.ndarray]:
    """Unit t with x2 ~ R x1 + t for normalised image points (N, 3), R known.

    The epipolar constraint x2ᵀ [t]× R x1 = 0 is linear in t: t · ((R x1) × x2) = 0. Two
    correspondences fix t ∝ a₁ × a₂ (RANSAC); the inliers' least squares (the smallest
    right singular vector) refines it; the sign puts the points in front of both cameras.
    """
    a = np.cross(x1 @ R.T, x2)
    norms = np.linalg.norm(a, axis=1)
    usable = norms > 1e-12
    a, x1, x2 = a[usable], x1[usable], x2[usable]
    if len(a) < 8:
        return np.zeros(3), np.zeros(len(a), bool)
    unit = a / np.linalg.norm(a, axis=1, keepdims=True)
    best, best_inliers = None, np.zeros(len(a), bool)
    for _ in range(iterations):
        i, j = rng.choice(len(a), 2, replace=False)
        t = np.cross(a[i], a[j])
        if np.linalg.norm(t) < 1e-12:
            continue
        t /= np.linalg.norm(t)
        inliers = np.abs(unit @ t) < threshold
        if inliers.sum() > best_inliers.sum():
            best, best_inliers = t, inliers
    if best is None:
        return np.zeros(3), best_inliers
    t = np.linalg.svd(a[best_inliers])[2][-1]
    # cheirality: depth of x1 along its ray, from x2 × (z R x1 + t) = 0
    Rx1 = x1[best_inliers] @ R.T
    cross_r = np.cross(x2[best_inliers], Rx1)
    cross_t = np.cross(x2[best_inliers], t)
    z = -np.einsum("ij,ij->i", cross_r, cross_t) / np.maximum(np.einsum("ij,ij->i", cross_r, cross_r), 1e-12)
    if np.median(z) < 0:
        t = -t
    return t, best_inliers


Masks = np.ndarray | Callable[[int], np.ndarray]


def _mask_getter(masks: Masks) -> Callable[[int], np.ndarray]:
    """t → (H, W) bool person mask of frame t, from a (T, H, W) stack or a function."""
    return masks if callable(masks) else masks.__getitem__


def _translation_step(
    gray_a: np.ndarray,
    gray_b: np.ndarray,
    allowed: np.ndarray,
    R_ba: np.ndarray,
    K: np.ndarray,
    wrist_a: np.ndarray | None,
    rng: np.random.Generator,
    radius_px: float,
    min_parallax_px: float,
) -> tuple[np.ndarray | None, float | None]:
    """(unit direction of t_ba, metric length or None) from frame a to frame b with the
    rotation R_ba known; (None, None) without enough tracks, (0, 0) without parallax.

    Parallax left after undoing the rotation, in pixels: ‖π(R_ba x_a) − x_b‖ · f_x for the
    normalised image points x; under ``min_parallax_px`` the step has no translation."""
    pa, pb = _tracks(gray_a, gray_b, allowed, 500)
    if len(pa) < 12:
        return None, None
    K_inv = np.linalg.inv(K)
    x1, x2 = np.c_[pa, np.ones(len(pa))] @ K_inv.T, np.c_[pb, np.ones(len(pb))] @ K_inv.T
    rotated = x1 @ R_ba.T
    parallax = np.linalg.norm((rotated[:, :2] / rotated[:, 2:] - x2[:, :2]) * K[0, 0], axis=1)
    if np.median(parallax) < min_parallax_px:
        return np.zeros(3), 0.0
    direction, inliers = translation_known_rotation(x1, x2, R_ba, 1.0 / K[0, 0], rng)
    return direction, _step_scale(R_ba, direction, pa[inliers], pb[inliers], K, wrist_a, radius_px)


def estimate_camera_motion(
    frames: Iterable[np.ndarray],
    masks: Masks,
    K: np.ndarray,
    wrist_cam: np.ndarray | None = None,
    static: bool = False,
    mask_margin_px: int = 8,
    radius_px: float = 60.0,
    baseline_frames: int = 10,
    min_parallax_px: float = 0.3,
    num_frames: int | None = None,
    max_step_deg: float = 180.0,
) -> np.ndarray:
    """(T, 4, 4) T_world_cam (world = the first camera) of ``frames``, (H, W, 3) RGB each.

    ``frames`` is any iterable (a (T, H, W, 3) array, or a decoder's generator) and is gone
    over once; ``masks`` the person masks (their pixels are not background), a (T, H, W)
    stack or a function t → (H, W) mask asked once per frame. Only the grey frames and
    masks of the last ``baseline_frames`` + 1 frames are held, so memory does not grow with
    the video. ``wrist_cam`` (T, 3) a hand's wrist in the camera frame (NaN where none) for
    the metric scale; ``static`` returns identities (a fixed camera) without reading a frame,
    for ``num_frames`` frames (default ``len(frames)``). A frame-to-frame rotation over
    ``max_step_deg`` (a head turns at most a few hundred degrees a second) is a failed
    estimate — the homography of something moving, a flipped solution — and is replaced by
    the last plausible one (the head keeps turning as it did).
    """
    if isinstance(frames, np.ndarray) and isinstance(masks, np.ndarray) and masks.shape != frames.shape[:3]:
        raise ShapeError("masks", str(frames.shape[:3]), masks.shape)
    if num_frames is None and hasattr(frames, "__len__"):
        num_frames = len(frames)
    if static:
        if num_frames is None:
            num_frames = sum(1 for _ in frames)
        return np.tile(np.eye(4), (num_frames, 1, 1))
    mask_of = _mask_getter(masks)
    size = 2 * mask_margin_px + 1
    element = np.ones((size, size), np.uint8)
    # Frames t − baseline_frames … t: step 1 pairs t with t − 1, step 2 with t − baseline_frames.
    window: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    poses: list[np.ndarray] = []
    rng = np.random.default_rng(0)
    relative: list[tuple[int, np.ndarray | None, float | None]] = []
    last_step = np.eye(3)
    for t, frame in enumerate(frames):
        mask = np.asarray(mask_of(t))
        if mask.shape != frame.shape[:2]:
            raise ShapeError(f"mask of frame {t}", str(frame.shape[:2]), mask.shape)
        window[t] = (cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY), mask)
        window.pop(t - baseline_frames - 1, None)
        poses.append(np.eye(4))
        if t == 0:
            continue
        # 1. Rotation from frame t − 1 (the essential matrix, or the homography without parallax).
        (gray_p, mask_p), (gray_t, mask_t) = window[t - 1], window[t]
        allowed = cv2.dilate((mask_p | mask_t).astype(np.uint8), element) == 0
        R, _, _, _ = relative_motion(gray_p, gray_t, allowed, K)
        if rotation_angle_deg(R) > max_step_deg:
            R = last_step
        last_step = R
        poses[t][:3, :3] = poses[t - 1][:3, :3] @ R.T
        # 2. Translation from frame a, ``baseline_frames`` back, with the rotation known:
        #    linear in t, so a few pixels of parallax suffice; metric by the hand's depth.
        a = max(0, t - baseline_frames)
        R_ba = poses[t][:3, :3].T @ poses[a][:3, :3]
        (gray_a, mask_a) = window[a]
        allowed = cv2.dilate((mask_a | mask_t).astype(np.uint8), element) == 0
        wrist_a = None if wrist_cam is None else wrist_cam[a]
        relative.append(
            (a, *_translation_step(gray_a, gray_t, allowed, R_ba, K, wrist_a, rng, radius_px, min_parallax_px))
        )
    n = len(poses)
    if num_frames is not None and n != num_frames:
        raise ShapeError("frames", f"{num_frames} frames", (n,))
    if n < 2:
        return np.tile(np.eye(4), (n, 1, 1))
    return _chain_translations(np.stack(poses), relative, baseline_frames)


def _chain_translations(
    poses: np.ndarray, relative: list[tuple[int, np.ndarray | None, float | None]], baseline_frames: int
) -> np.ndarray:
    """``poses`` (T, 4, 4) with their rotations set, given the translation of each frame t ≥ 1
    from its frame a: centres chained, c_t = c_a + R_world_a (−R_baᵀ s d) with d the unit
    direction and s its metric length (the median of the known lengths where a step has
    none), smoothed (Savitzky–Golay over 2 ``baseline_frames`` + 1 frames), c_0 = 0."""
    n = len(poses)
    known = [r[2] for r in relative if r[2] is not None and np.isfinite(r[2]) and r[2] > 0]
    fallback = float(np.median(known)) if known else 0.0
    centres = np.zeros((n, 3))
    for t, (a, direction, scale) in enumerate(relative, start=1):
        if direction is None:
            centres[t] = centres[t - 1]
            continue
        length = scale if scale is not None and scale > 0 else fallback
        R_ba = poses[t, :3, :3].T @ poses[a, :3, :3]
        # x_b = R_ba x_a + t_ba: camera b's centre in camera a is −R_baᵀ t_ba
        centres[t] = centres[a] + poses[a, :3, :3] @ (-R_ba.T @ (length * direction))
    if n > 2 * baseline_frames + 1:
        from scipy.signal import savgol_filter

        centres = savgol_filter(centres, 2 * baseline_frames + 1, 2, axis=0)
    poses[:, :3, 3] = centres - centres[0]
    return poses
