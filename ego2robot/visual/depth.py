"""Scene depth for the gripper's occlusion test (Eq. 9): sensor, built-in plane, or a model.

- ``sensor``: the source's own depth maps, when the episode has them.
- ``builtin`` (CPU, no model): a support plane. Tabletop manipulation happens on a surface,
  and objects rest on it where they are grasped and released: the TCP positions at the
  grasp and release events (:func:`grasp_events`) are fitted by a plane (SVD), placed
  through their lowest point along its normal, and intersected with every pixel ray
  (:func:`ego2robot.geometry.plane.plane_depth`). The
  TCP sits at the grasped object's centre, so the plane lies that much (a few centimetres)
  above the true surface — a coarse estimate; sensor depth or a depth model is better. When
  the points are nearly collinear (one pick-and-place), the plane is the one through that
  line whose normal is closest to ``up`` (the world's up axis: ``provenance.world_up`` of
  the episode, z by default). Pixels whose ray misses the plane in front of the camera get
  +inf (nothing occludes there).
- plug-ins (e.g. Depth Anything): any :class:`DepthModel`; :class:`TorchScriptDepth` loads
  a TorchScript file from a local path (no download) and its relative depth is scaled to
  metres by the median ratio to the support plane outside the hand mask.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ego2robot.errors import ConfigError, InputError
from ego2robot.settings import section

WORLD_UP = np.array([0.0, 0.0, 1.0])  # world z, the default "up" of fit_support_plane


@section("depth")
@dataclass
class DepthSettings:
    """The ``depth`` section of ``params.yaml`` (no defaults: :mod:`ego2robot.settings`)."""

    estimator: str  # builtin (the support plane) or a depth-model plug-in's name
    settings: dict[str, Any]  # per-plug-in settings, free-form, keyed by plug-in name
    use_sensor_depth: bool  # an episode's sensor depth, when it has one, instead of the estimator


def grasp_events(width: np.ndarray) -> np.ndarray:
    """Frames where the gripper finishes closing (grasp) or starts opening (release): the
    crossings of the midpoint between the episode's narrowest and widest opening."""
    width = np.asarray(width, float)
    finite = np.isfinite(width)
    if finite.sum() < 2:
        return np.flatnonzero(finite)
    mid = 0.5 * (np.nanmin(width) + np.nanmax(width))
    closed = np.where(finite, width < mid, False)
    edges = np.flatnonzero(np.diff(closed.astype(int)) != 0) + 1
    return edges


def fit_support_plane(points: np.ndarray, up: np.ndarray = WORLD_UP) -> tuple[np.ndarray, float]:
    """Plane n·x = c (unit n, pointing like ``up``) under the (N, 3) points."""
    points = np.asarray(points, float)
    points = points[np.isfinite(points).all(axis=1)]
    if len(points) < 2:
        raise ValueError("need at least two finite points for a support plane")
    centred = points - points.mean(axis=0)
    _, singular, vt = np.linalg.svd(centred, full_matrices=False)
    if len(singular) >= 2 and singular[1] > 0.15 * singular[0]:
        normal = vt[-1]
    else:  # nearly a line: the plane through it whose normal is closest to up
        line = vt[0]
        normal = up - (up @ line) * line
        if np.linalg.norm(normal) < 1e-9:
            normal = vt[-1]
    normal = normal / np.linalg.norm(normal)
    if normal @ up < 0:
        normal = -normal
    return normal, float(np.min(points @ normal))


class DepthModel(Protocol):
    """A monocular depth plug-in: RGB (H, W, 3) uint8 → depth (H, W), metric or relative.

    ``relative``: the output is known only up to scale (the stage scales it to the support
    plane); ``disparity`` (optional, default false): the output is inverse depth up to
    scale and shift (Depth Anything, MiDaS), aligned by :func:`align_disparity_to_plane`."""

    relative: bool

    def __call__(self, rgb: np.ndarray) -> np.ndarray: ...


class TorchScriptDepth:
    """A TorchScript depth network from a local file (input: 1×3×H×W float in [0, 1])."""

    relative = True

    def __init__(self, path: str | Path) -> None:
        import torch

        path = Path(path)
        if not path.is_file():
            raise ConfigError("depth.settings.<plugin>.path", f"model file not found: {path}")
        try:
            self.model = torch.jit.load(str(path), map_location="cpu").eval()
        except RuntimeError as exc:
            raise InputError(path, f"not a TorchScript model ({exc})") from exc
        self.torch = torch

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        torch = self.torch
        image = torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1)[None].float() / 255.0
        with torch.inference_mode():
            out = self.model(image)
        depth = out.squeeze().numpy().astype(np.float32)
        if depth.shape != rgb.shape[:2]:
            raise InputError("depth model", f"returned shape {depth.shape} for an image of {rgb.shape[:2]}")
        return depth


def scale_to_plane(relative: np.ndarray, plane: np.ndarray, exclude: np.ndarray) -> np.ndarray:
    """Metric depth from a relative one: the median ratio to the plane depth on the pixels
    where both are finite and ``exclude`` (the hand mask) is false."""
    usable = np.isfinite(plane) & np.isfinite(relative) & (relative > 0) & ~exclude
    if not usable.any():
        return np.full_like(relative, np.inf)
    return relative * float(np.median(plane[usable] / relative[usable]))


def align_disparity_to_plane(disparity: np.ndarray, plane: np.ndarray, exclude: np.ndarray) -> np.ndarray:
    """Metric depth from an affine-invariant inverse depth d (scale and shift unknown).

    On the pixels where the support plane's depth z_p is finite and ``exclude`` (the hand
    mask) is false, least squares gives s, t with s·d + t ≈ 1 / z_p; then z = 1 / (s·d + t)
    where that is positive, +inf (nothing occludes) elsewhere. Inverting first and scaling
    after would keep the model's shift as a depth-dependent error. Fewer than 16 usable
    pixels, or a fit that is not increasing in d, give +inf everywhere."""
    d = np.asarray(disparity, np.float64)
    usable = np.isfinite(plane) & (plane > 0) & np.isfinite(d) & ~exclude
    if usable.sum() < 16:
        return np.full(d.shape, np.inf, np.float32)
    A = np.stack([d[usable], np.ones(int(usable.sum()))], axis=1)
    (scale, shift), *_ = np.linalg.lstsq(A, 1.0 / plane[usable].astype(np.float64), rcond=None)
    if not scale > 0:
        return np.full(d.shape, np.inf, np.float32)
    inverse = scale * d + shift
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(inverse > 0, 1.0 / inverse, np.inf)
    return z.astype(np.float32)
