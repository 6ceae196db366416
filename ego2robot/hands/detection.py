"""Per-frame hand detections and their lift to metric 3D in the camera frame.

A detector (the built-in or a WiLoR-class plug-in) reports, per hand it sees: 21 image
keypoints (OpenPose order, pixels), a left/right label in the *person's* convention (not
the mirrored image's), a score, and the hand's metric shape — the 21 keypoints in metres
relative to the wrist, in camera-aligned axes (MediaPipe's "world landmarks", MANO joints).

:func:`lift_to_camera` finds the translation t that puts the shape where the image saw it:

    min_t Σ_i ‖π(K (S_i + t)) − u_i‖²,   π(x, y, z) = (x/z, y/z)

Multiplying out the projection gives two equations linear in t per keypoint,
fx (S_x + t_x) + (cx − u)(S_z + t_z) = 0 and fy (S_y + t_y) + (cy − v)(S_z + t_z) = 0, whose
least-squares solution starts a Gauss–Newton refinement of the true reprojection error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ego2robot.errors import ShapeError


@dataclass
class Detection:
    """One hand seen in one frame."""

    keypoints_2d: np.ndarray  # (21, 2) pixels
    label: str  # "left" | "right", the person's hand
    score: float
    shape_m: np.ndarray  # (21, 3) metres, wrist-relative, camera-aligned axes
    keypoints_cam: np.ndarray | None = None  # (21, 3) after lift_to_camera
    recovered: bool = False  # found by a second look (a crop, a rotation): kept only if confirmed over time

    @property
    def size_px(self) -> float:
        """The hand's extent in the image: the larger side of its keypoints' bounding box."""
        return float(np.ptp(self.keypoints_2d, axis=0).max())


def _linear_translation(shape: np.ndarray, uv: np.ndarray, K: np.ndarray) -> np.ndarray:
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    rows, rhs = [], []
    for (sx, sy, sz), (u, v) in zip(shape, uv):
        rows.append([fx, 0.0, cx - u])
        rhs.append(-(fx * sx + (cx - u) * sz))
        rows.append([0.0, fy, cy - v])
        rhs.append(-(fy * sy + (cy - v) * sz))
    t, *_ = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)
    return t


def lift_to_camera(
    shape_m: np.ndarray, keypoints_2d: np.ndarray, K: np.ndarray, min_depth_m: float = 0.02
) -> np.ndarray:
    """(21, 3) camera-frame keypoints: ``shape_m`` translated to reproject onto
    ``keypoints_2d`` through ``K`` (see the module docstring)."""
    shape = np.asarray(shape_m, float)
    uv = np.asarray(keypoints_2d, float)
    if shape.shape != (21, 3) or uv.shape != (21, 2):
        raise ShapeError("hand shape / keypoints", "(21, 3) and (21, 2)", shape.shape + uv.shape)
    ok = np.isfinite(uv).all(axis=1) & np.isfinite(shape).all(axis=1)
    if ok.sum() < 4:
        return np.full((21, 3), np.nan)
    t0 = _linear_translation(shape[ok], uv[ok], K)
    t0[2] = max(t0[2], min_depth_m - shape[ok, 2].min())

    def residual(t: np.ndarray) -> np.ndarray:
        p = shape[ok] + t
        z = np.maximum(p[:, 2], 1e-6)
        return np.concatenate(
            [K[0, 0] * p[:, 0] / z + K[0, 2] - uv[ok, 0], K[1, 1] * p[:, 1] / z + K[1, 2] - uv[ok, 1]]
        )

    t = least_squares(residual, t0, method="lm").x
    return shape + t


def lift_assigned(
    assigned: list[dict[str, Detection]], side: str, K: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One hand's track from per-frame assignments (side → detection): its lifted
    keypoints (T, 21, 3), image keypoints (T, 21, 2) — NaN where the hand was not
    assigned — and scores (T,)."""
    n = len(assigned)
    lifted, uv, score = np.full((n, 21, 3), np.nan), np.full((n, 21, 2), np.nan), np.zeros(n)
    for t, frame in enumerate(assigned):
        if side in frame:
            det = frame[side]
            lifted[t] = lift_to_camera(det.shape_m, det.keypoints_2d, K)
            uv[t], score[t] = det.keypoints_2d, det.score
    return lifted, uv, score
