"""The pinhole camera in OpenCV's convention and its MuJoCo counterpart.

OpenCV camera axes: x right, y down, z forward (the optical axis). MuJoCo cameras look
along their local −z with y up, so ``R_world_cammj = R_world_camcv · diag(1, −1, −1)``.

Pixel coordinates follow OpenCV: the centre of pixel (u, v) is at (u, v), so an image of
width W spans u ∈ [−0.5, W − 0.5] and a centred principal point is ``(W − 1) / 2``.
MuJoCo renders a symmetric frustum over the whole image, whose vertical field of view
relates to the focal length by ``fy = (H / 2) / tan(fovy / 2)``.
"""

from __future__ import annotations

import numpy as np

from ego2robot.errors import ShapeError

CV_TO_MUJOCO = np.diag([1.0, -1.0, -1.0])
WORLD_UP = np.array([0.0, 0.0, 1.0])  # world z, the default "up" of look_at_rotation


def intrinsics_from_fovy(width: int, height: int, fovy_deg: float) -> np.ndarray:
    """3×3 K of a square-pixel camera with vertical field of view ``fovy_deg``, centred."""
    fy = (height / 2.0) / np.tan(np.deg2rad(fovy_deg) / 2.0)
    return np.array([[fy, 0.0, (width - 1) / 2.0], [0.0, fy, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def scale_intrinsics(K: np.ndarray, sx: float, sy: float | None = None) -> np.ndarray:
    """K of the image resized by ``sx`` horizontally and ``sy`` (default ``sx``) vertically.

    With pixel centres at integer coordinates, a resized pixel centre u' relates to the
    original u by u' + ½ = s (u + ½), so c' = s (c + ½) − ½ and f' = s f.
    """
    sy = sx if sy is None else sy
    Ks = np.asarray(K, float).copy()
    Ks[0] *= sx
    Ks[1] *= sy
    Ks[0, 2] += 0.5 * sx - 0.5
    Ks[1, 2] += 0.5 * sy - 0.5
    return Ks


def look_at_rotation(forward: np.ndarray, up: np.ndarray = WORLD_UP) -> np.ndarray:
    """R_world_cam (OpenCV axes) whose optical axis is ``forward`` and whose image 'down'
    is as close as possible to −``up``."""
    z = np.asarray(forward, dtype=np.float64)
    z = z / np.linalg.norm(z)
    x = np.cross(z, up)
    norm = np.linalg.norm(x)
    if norm < 1e-9:
        raise ValueError(f"forward {forward} is parallel to up {up}")
    x /= norm
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def project(points_cam: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Project (..., 3) camera-frame points to (..., 2) pixels; z ≤ 0 gives NaN."""
    points_cam = np.asarray(points_cam, dtype=np.float64)
    if points_cam.shape[-1] != 3:
        raise ShapeError("points_cam", "(..., 3)", points_cam.shape)
    z = points_cam[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (points_cam[..., :2] / z[..., None]) * np.diag(K)[:2] + K[:2, 2]
    uv[z <= 0] = np.nan
    return uv


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4×4 rigid transform to (..., 3) points."""
    points = np.asarray(points, dtype=np.float64)
    return points @ T[:3, :3].T + T[:3, 3]


def invert_transform(T: np.ndarray) -> np.ndarray:
    """Inverse of (..., 4, 4) rigid transforms without a general matrix inverse."""
    T = np.asarray(T, dtype=np.float64)
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    out = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, t)
    out[..., 3, 3] = 1.0
    return out
