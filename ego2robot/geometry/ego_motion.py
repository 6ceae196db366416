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

Limit (measured on the synthetic source, 15 fps, ±2 cm head drift): rotations come back
within 0.64° median (1.1° worst over 8 s); the head's translation shows less than a pixel of
parallax between consecutive frames, so those steps count as pure rotation and the
translation is not recovered (its error equals the drift itself, 2.6 cm median). Registering
to keyframes further apart made the essential matrices, and the rotations, worse (2.2°).
"""

from __future__ import annotations

import cv2
import numpy as np

from ego2robot.errors import ShapeError


def _orthonormal(R: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(R)
    out = u @ vt
    return out if np.linalg.det(out) > 0 else -out


def _tracks(gray_a: np.ndarray, gray_b: np.ndarray, allowed: np.ndarray, max_corners: int) -> tuple[np.ndarray, np.ndarray]:
    points = cv2.goodFeaturesToTrack(gray_a, max_corners, 0.01, 7, mask=allowed.astype(np.uint8))
    if points is None:
        return np.empty((0, 2)), np.empty((0, 2))
    moved, status, _ = cv2.calcOpticalFlowPyrLK(gray_a, gray_b, points, None, maxLevel=3)
    ok = status[:, 0] == 1
    return points[ok, 0].astype(np.float64), moved[ok, 0].astype(np.float64)


def relative_motion(gray_a: np.ndarray, gray_b: np.ndarray, allowed: np.ndarray, K: np.ndarray,
                    min_parallax_px: float = 1.0, max_corners: int = 500) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """(R, t_unit, inlier points in a, in b) with x_b ~ K (R X_a + t): camera a → camera b."""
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
    keep = mask[:, 0] > 0
    return R, t[:, 0], a[keep], b[keep]


def _step_scale(R: np.ndarray, t: np.ndarray, a: np.ndarray, b: np.ndarray, K: np.ndarray,
                wrist_cam: np.ndarray | None, radius_px: float) -> float | None:  # fmt: skip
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


def estimate_camera_motion(frames: np.ndarray, masks: np.ndarray, K: np.ndarray, wrist_cam: np.ndarray | None = None,
                           static: bool = False, mask_margin_px: int = 8, radius_px: float = 60.0) -> np.ndarray:  # fmt: skip
    """(T, 4, 4) T_world_cam (world = the first camera) of ``frames`` (T, H, W, 3) RGB.

    ``masks`` (T, H, W) person masks (their pixels are not background); ``wrist_cam``
    (T, 3) a hand's wrist in the camera frame (NaN where none) for the metric scale;
    ``static`` returns identities (a fixed camera).
    """
    n = len(frames)
    if masks.shape != frames.shape[:3]:
        raise ShapeError("masks", str(frames.shape[:3]), masks.shape)
    poses = np.tile(np.eye(4), (n, 1, 1))
    if static or n < 2:
        return poses
    size = 2 * mask_margin_px + 1
    element = np.ones((size, size), np.uint8)
    gray = [cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in frames]
    steps, scales = [], []
    for k in range(n - 1):
        allowed = cv2.dilate((masks[k] | masks[k + 1]).astype(np.uint8), element) == 0
        R, t, a, b = relative_motion(gray[k], gray[k + 1], allowed, K)
        steps.append((R, t))
        scales.append(_step_scale(R, t, a, b, K, None if wrist_cam is None else wrist_cam[k], radius_px))
    known = [s for s in scales if s is not None and np.isfinite(s)]
    fallback = float(np.median(known)) if known else 0.0
    for k, ((R, t), scale) in enumerate(zip(steps, scales)):
        T_b_a = np.eye(4)  # camera k → camera k+1
        T_b_a[:3, :3], T_b_a[:3, 3] = R, t * (scale if scale is not None else fallback)
        poses[k + 1] = poses[k] @ np.linalg.inv(T_b_a)
    return poses
