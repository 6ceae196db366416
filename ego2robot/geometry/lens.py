"""Lens distortion: undistorting wide-angle head-camera frames to the pinhole model.

Every stage after the source (the hand lift, the camera motion, the renderer, the exported
intrinsics) assumes a pinhole camera, u = fx x/z + cx. A wide-angle head camera (GoPro,
Aria's RGB camera, most action cameras) bends straight lines; its frames are resampled once,
at the source, into the pinhole image of a new K, and that K is what the episode records.

Two lens models, in OpenCV's conventions, on normalised coordinates (x, y) = (X/Z, Y/Z):

- ``radtan`` (Brown–Conrady), coefficients ``[k1, k2, p1, p2, k3?, k4?, k5?, k6?]``
  (4, 5 or 8): with r² = x² + y²,
  x_d = x (1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶) + 2 p1 x y + p2 (r² + 2 x²),
  and y_d alike with p1, p2 swapped.
- ``fisheye`` (Kannala–Brandt, OpenCV's ``cv2.fisheye``), coefficients ``[k1, k2, k3, k4]``:
  with θ = atan(r), θ_d = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸) and (x_d, y_d) = (θ_d / r) (x, y).
  All-zero coefficients are the ideal equidistant lens, r_pixels = f θ: the documented
  default for a wide-angle camera nobody calibrated (``docs/sources.md``).

Then u = fx x_d + cx, v = fy y_d + cy with the *recorded* K. Distortion coefficients act on
normalised coordinates, so they hold at any image scale once K is rescaled.

``balance`` picks the new K: 0 keeps only pixels the lens saw (the pinhole image is cropped
to the recorded image's inner region, no empty corners), 1 keeps every recorded pixel (the
pinhole image shows empty corners, filled black). OpenCV's own choice for the fisheye model
(``estimateNewCameraMatrixForUndistortRectify``) looks only at the sides' midpoints and at
balance 1 still cuts the corners, so both models use :func:`undistortion`'s definition.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ego2robot.errors import ShapeError

MODELS = ("radtan", "fisheye")
RADTAN_LENGTHS = (4, 5, 8)


@dataclass(frozen=True)
class Undistortion:
    """A resampling from recorded frames of one size to pinhole frames of the same size."""

    map_x: np.ndarray  # (H, W) float32: the recorded column each pinhole pixel reads
    map_y: np.ndarray  # (H, W) float32: the recorded row
    K: np.ndarray  # (3, 3) pinhole intrinsics of the undistorted frames

    def apply(self, frame: np.ndarray) -> np.ndarray:
        """The pinhole image of one (H, W, C) recorded frame (bilinear)."""
        if frame.shape[:2] != self.map_x.shape:
            raise ShapeError("frame", f"{self.map_x.shape} + (C,), the undistortion maps' size", frame.shape)
        return cv2.remap(frame, self.map_x, self.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)


def check_coefficients(model: str, coeffs: np.ndarray) -> np.ndarray:
    """``coeffs`` as float64, checked against ``model``'s length (see the module docstring)."""
    coeffs = np.asarray(coeffs, dtype=float).ravel()
    if model == "fisheye":
        if coeffs.size != 4:
            raise ShapeError("fisheye distortion coeffs", "(4,): [k1, k2, k3, k4]", coeffs.shape)
    elif model == "radtan":
        if coeffs.size not in RADTAN_LENGTHS:
            raise ShapeError(
                "radtan distortion coeffs", "(4,), (5,) or (8,): [k1, k2, p1, p2, k3?, k4?, k5?, k6?]", coeffs.shape
            )
    else:
        raise ValueError(f"lens model must be one of {MODELS}, got {model!r}")
    return coeffs


def distort_points(points_cam: np.ndarray, K: np.ndarray, model: str, coeffs: np.ndarray) -> np.ndarray:
    """(N, 2) recorded pixels of (N, 3) camera-frame points (z > 0) seen through the lens."""
    coeffs = check_coefficients(model, coeffs)
    points = np.asarray(points_cam, dtype=float).reshape(-1, 1, 3)
    zero = np.zeros(3)
    if model == "fisheye":
        uv, _ = cv2.fisheye.projectPoints(points, zero, zero, np.asarray(K, float), coeffs)
    else:
        uv, _ = cv2.projectPoints(points, zero, zero, np.asarray(K, float), coeffs)
    return uv.reshape(-1, 2)


def undistortion(
    K: np.ndarray, model: str, coeffs: np.ndarray, size: tuple[int, int], balance: float = 0.0
) -> Undistortion:
    """The maps from recorded frames of ``size`` (width, height), taken with intrinsics
    ``K`` through the lens ``model``/``coeffs``, to pinhole frames of the same size.

    The pinhole K is centred, with the recorded fy/fx: its focal length f interpolates
    1/f between f_crop (the widest view whose every pixel the lens saw, found by bisection
    on the image border) and f_keep (the narrowest view that holds every recorded border
    pixel): 1/f = (1 − balance)/f_crop + balance/f_keep."""
    coeffs = check_coefficients(model, coeffs)
    if not 0.0 <= balance <= 1.0:
        raise ValueError(f"balance must lie in [0, 1], got {balance}")
    K = np.asarray(K, dtype=float)
    width, height = int(size[0]), int(size[1])
    aspect = K[1, 1] / K[0, 0]
    border = _border_pixels(width, height)
    centre = np.array([(width - 1) / 2.0, (height - 1) / 2.0])

    def pinhole(f: float) -> np.ndarray:
        return np.array([[f, 0.0, centre[0]], [0.0, f * aspect, centre[1]], [0.0, 0.0, 1.0]])

    # f_keep: every recorded border pixel's ray inside the pinhole image. Past the radius
    # where a radtan polynomial stops growing its inverse does not exist: border pixels
    # whose ray does not reproject onto them are left out.
    rays = undistort_points(border, K, model, coeffs)
    back = distort_points(np.column_stack([rays, np.ones(len(rays))]), K, model, coeffs)
    rays = rays[np.linalg.norm(back - border, axis=1) < 0.5]
    f_keep = np.inf
    if len(rays):
        with np.errstate(divide="ignore"):
            f_keep = float(
                np.min(np.minimum(centre[0] / np.abs(rays[:, 0]), centre[1] / (aspect * np.abs(rays[:, 1]))))
            )

    # f_crop: the smallest f whose pinhole border the lens saw (larger f only zooms in)
    def sees_all(f: float) -> bool:
        uv = distort_points(
            np.column_stack([border, np.ones(len(border))]) @ np.linalg.inv(pinhole(f)).T, K, model, coeffs
        )
        return bool(((uv >= -0.5) & (uv <= [width - 0.5, height - 0.5])).all())

    if not np.isfinite(f_keep):  # no border pixel has a ray: start the search well below K's f
        f_keep = 0.25 * K[0, 0]
    lo, hi = f_keep, max(K[0, 0], f_keep) * 4.0
    while not sees_all(hi):
        hi *= 2.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if sees_all(mid) else (mid, hi)
    f_crop = hi
    f = 1.0 / ((1.0 - balance) / f_crop + balance / f_keep)
    K_new = pinhole(f)
    if model == "fisheye":
        map_x, map_y = cv2.fisheye.initUndistortRectifyMap(K, coeffs, np.eye(3), K_new, (width, height), cv2.CV_32FC1)
    else:
        map_x, map_y = cv2.initUndistortRectifyMap(K, coeffs, np.eye(3), K_new, (width, height), cv2.CV_32FC1)
    return Undistortion(map_x, map_y, K_new)


def undistort_points(uv: np.ndarray, K: np.ndarray, model: str, coeffs: np.ndarray) -> np.ndarray:
    """(N, 2) normalised pinhole coordinates (x/z, y/z) of (N, 2) recorded pixels."""
    coeffs = check_coefficients(model, coeffs)
    points = np.asarray(uv, dtype=float).reshape(-1, 1, 2)
    if model == "fisheye":
        return cv2.fisheye.undistortPoints(points, np.asarray(K, float), coeffs).reshape(-1, 2)
    return cv2.undistortPoints(points, np.asarray(K, float), coeffs).reshape(-1, 2)


def _border_pixels(width: int, height: int, per_side: int = 64) -> np.ndarray:
    """(4 per_side, 2) pixels evenly along the image's outer edge (pixel centres)."""
    xs, ys = np.linspace(0, width - 1, per_side), np.linspace(0, height - 1, per_side)
    return np.concatenate(
        [
            np.column_stack([xs, np.zeros_like(xs)]),
            np.column_stack([xs, np.full_like(xs, height - 1)]),
            np.column_stack([np.zeros_like(ys), ys]),
            np.column_stack([np.full_like(ys, width - 1), ys]),
        ]
    )


def equidistant_intrinsics(width: int, height: int, fovy_deg: float) -> np.ndarray:
    """K of an ideal equidistant (fisheye, r = f θ) lens whose image height spans
    ``fovy_deg``: f = (height / 2) / (fovy / 2 in radians), centred principal point."""
    f = (height / 2.0) / np.deg2rad(fovy_deg / 2.0)
    return np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])
