"""Path B's hands against recorded 3D hands (EgoDex's mocap, the synthetic source's joints).

Everything is in one camera frame (OpenCV axes, metres) and one image (the working size the
intrinsics K belong to). Per hand, over the frames where its recorded wrist is *in view*
(z > ``min_depth_m`` and the projection π(K X₀) inside the image):

- ``tracked_in_view``: the share of those frames where the estimate is valid;
- ``swaps``: tracked in-view frames where the estimate sits on the other hand — its
  projected keypoints lie nearer (median over the 21) to the other hand's projected recorded
  keypoints than to its own, the other hand being in front of the camera;
- ``wrist_px``: ‖π(K X̂₀) − π(K X₀)‖, pixels at the working size;
- ``ray_deg``: the angle between the wrists' viewing rays, acos(X̂₀·X₀ / ‖X̂₀‖‖X₀‖);
- ``depth_ratio``: ẑ₀ / z₀ (the wrist's depth along the optical axis);
- ``wrist_cm``: ‖X̂₀ − X₀‖;
- ``knuckle_depth_ratio`` and ``knuckle_cm``: the same on the mean of the four finger MCPs
  (keypoints 5, 9, 13, 17). Two skeletons rarely put their wrist at the same point (EgoDex's
  ``Hand`` joint lies ~3 cm nearer the camera than MediaPipe's wrist landmark on the shared
  episodes, docs/path-b.md), while the knuckles are the same joints in both.

Each figure is the median over the tracked in-view frames that are not swaps.

:func:`projection_offsets` measures the recording's own camera against the video: the 2D
offset between the recorded joints projected through K and an estimator's image joints, and
the scale between the two (how much larger the recording's hand appears than the one in the
picture). :func:`parallax_depth` gives an independent depth: image points of a hand that
stands still, triangulated between two frames with the recorded camera poses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ego2robot.errors import ShapeError
from ego2robot.geometry.camera import invert_transform, project

KNUCKLES = (5, 9, 13, 17)


@dataclass(frozen=True)
class HandFigures:
    """One hand of one episode (medians over its tracked, in-view, unswapped frames)."""

    side: str
    in_view: int
    tracked_in_view: float
    swaps: int
    wrist_px: float
    ray_deg: float
    depth_ratio: float
    wrist_cm: float
    knuckle_depth_ratio: float
    knuckle_cm: float


def _check(name: str, array: np.ndarray, tail: tuple[int, ...]) -> np.ndarray:
    array = np.asarray(array, float)
    if array.ndim != 1 + len(tail) or array.shape[1:] != tail:
        raise ShapeError(name, f"(T, {', '.join(map(str, tail))})", array.shape)
    return array


def in_view(truth_cam: np.ndarray, K: np.ndarray, size: tuple[int, int], min_depth_m: float = 0.05) -> np.ndarray:
    """(T,) whether the recorded wrist lies in front of the camera and projects inside the
    ``size`` = (width, height) image."""
    truth_cam = _check("recorded keypoints", truth_cam, (21, 3))
    wrist = truth_cam[:, 0]
    width, height = size
    with np.errstate(invalid="ignore", divide="ignore"):
        uv = project(wrist, K)
        ok = np.isfinite(wrist).all(axis=1) & (wrist[:, 2] > min_depth_m)
        return ok & (uv[:, 0] >= 0) & (uv[:, 0] < width) & (uv[:, 1] >= 0) & (uv[:, 1] < height)


def _median(values: np.ndarray) -> float:
    return float(np.median(values)) if len(values) else float("nan")


def _image_distance(a_cam: np.ndarray, b_cam: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(T,) median over the 21 keypoints of the distance between their projections."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.median(np.linalg.norm(project(a_cam, K) - project(b_cam, K), axis=-1), axis=-1)


def compare_hand(
    side: str,
    estimate_cam: np.ndarray,
    valid: np.ndarray,
    truth_cam: np.ndarray,
    other_truth_cam: np.ndarray | None,
    K: np.ndarray,
    size: tuple[int, int],
) -> HandFigures:
    """The figures of the module docstring for one hand: ``estimate_cam`` (T, 21, 3) and
    ``valid`` (T,) from Path B, ``truth_cam`` (T, 21, 3) the recorded hand of the same side,
    ``other_truth_cam`` the recorded other hand (None when the recording has only one)."""
    estimate_cam = _check("estimated keypoints", estimate_cam, (21, 3))
    truth_cam = _check("recorded keypoints", truth_cam, (21, 3))
    valid = np.asarray(valid, bool)
    if len(estimate_cam) != len(truth_cam) or len(valid) != len(truth_cam):
        raise ShapeError("estimate / valid / truth", f"the same T ({len(truth_cam)})", (len(estimate_cam), len(valid)))
    seen = in_view(truth_cam, K, size)
    tracked = seen & valid & np.isfinite(estimate_cam).all(axis=(1, 2))
    swapped = np.zeros(len(truth_cam), bool)
    if other_truth_cam is not None:
        other = _check("recorded other hand", other_truth_cam, (21, 3))
        ahead = np.isfinite(other).all(axis=(1, 2)) & (other[:, 0, 2] > 0)
        with np.errstate(invalid="ignore"):
            swapped = (
                tracked
                & ahead
                & (_image_distance(estimate_cam, other, K) < _image_distance(estimate_cam, truth_cam, K))
            )
    use = tracked & ~swapped
    est, ref = estimate_cam[use], truth_cam[use]
    wrist_est, wrist_ref = est[:, 0], ref[:, 0]
    cosine = np.sum(wrist_est * wrist_ref, axis=1) / (
        np.linalg.norm(wrist_est, axis=1) * np.linalg.norm(wrist_ref, axis=1)
    )
    knuckle_est, knuckle_ref = est[:, KNUCKLES].mean(axis=1), ref[:, KNUCKLES].mean(axis=1)
    return HandFigures(
        side=side,
        in_view=int(seen.sum()),
        tracked_in_view=float(tracked.sum() / seen.sum()) if seen.any() else float("nan"),
        swaps=int(swapped.sum()),
        wrist_px=_median(np.linalg.norm(project(wrist_est, K) - project(wrist_ref, K), axis=1)),
        ray_deg=_median(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))),
        depth_ratio=_median(wrist_est[:, 2] / wrist_ref[:, 2]),
        wrist_cm=_median(100 * np.linalg.norm(wrist_est - wrist_ref, axis=1)),
        knuckle_depth_ratio=_median(knuckle_est[:, 2] / knuckle_ref[:, 2]),
        knuckle_cm=_median(100 * np.linalg.norm(knuckle_est - knuckle_ref, axis=1)),
    )


def compare_grippers(
    position_a: np.ndarray,
    width_a: np.ndarray,
    valid_a: np.ndarray,
    position_b: np.ndarray,
    width_b: np.ndarray,
    valid_b: np.ndarray,
) -> tuple[float, float, int]:
    """(median TCP distance in cm, median |width difference| in cm, frames compared) between
    two gripper tracks of one hand in one frame (e.g. ``position_cam`` of two
    ``gripper.parquet``), over the frames both mark valid."""
    position_a, position_b = _check("TCP a", position_a, (3,)), _check("TCP b", position_b, (3,))
    both = np.asarray(valid_a, bool) & np.asarray(valid_b, bool)
    both &= np.isfinite(position_a).all(axis=1) & np.isfinite(position_b).all(axis=1)
    both &= np.isfinite(width_a) & np.isfinite(width_b)
    tcp = 100 * np.linalg.norm(position_a[both] - position_b[both], axis=1)
    width = 100 * np.abs(np.asarray(width_a, float)[both] - np.asarray(width_b, float)[both])
    return _median(tcp), _median(width), int(both.sum())


@dataclass(frozen=True)
class ProjectionOffsets:
    """The recording's hand projected through K against an estimator's image joints."""

    frames: int
    offset_px: float  # median over frames of the median per-joint distance
    centroid_px: float  # median distance between the two skeletons' 2D centroids
    scale: float  # median size of the image hand over the projected recorded hand


def projection_offsets(truth_cam: np.ndarray, image_joints: np.ndarray, K: np.ndarray) -> ProjectionOffsets:
    """``truth_cam`` (N, 21, 3) recorded hands and ``image_joints`` (N, 21, 2) an estimator's
    joints of the same hands in the same frames (rows matched by the caller).

    ``scale`` is the least-squares similarity scale from the projected recorded joints to
    the image joints, sqrt(Σ‖b − b̄‖² / Σ‖a − ā‖²) over the joints past the wrist (whose
    definition differs between skeletons); < 1 means the recording's hand projects larger than
    the hand in the picture — nearer than it is, or bigger."""
    truth_cam = _check("recorded keypoints", truth_cam, (21, 3))
    image_joints = _check("image joints", image_joints, (21, 2))
    if len(truth_cam) != len(image_joints):
        raise ShapeError("image joints", f"({len(truth_cam)}, 21, 2)", image_joints.shape)
    if not len(truth_cam):
        return ProjectionOffsets(0, float("nan"), float("nan"), float("nan"))
    a = project(truth_cam, K)
    b = image_joints
    offset = np.median(np.linalg.norm(a - b, axis=-1), axis=-1)
    centroid = np.linalg.norm(a.mean(axis=1) - b.mean(axis=1), axis=-1)
    fingers = slice(1, 21)
    spread_a = ((a[:, fingers] - a[:, fingers].mean(axis=1, keepdims=True)) ** 2).sum(axis=(1, 2))
    spread_b = ((b[:, fingers] - b[:, fingers].mean(axis=1, keepdims=True)) ** 2).sum(axis=(1, 2))
    return ProjectionOffsets(len(a), _median(offset), _median(centroid), _median(np.sqrt(spread_b / spread_a)))


def triangulate(
    uv_a: np.ndarray, uv_b: np.ndarray, T_world_cam_a: np.ndarray, T_world_cam_b: np.ndarray, K: np.ndarray
) -> np.ndarray:
    """(N, 3) points in camera a's frame seen at pixels ``uv_a`` (N, 2) from camera a and at
    ``uv_b`` from camera b: the midpoint of the shortest segment between the two viewing rays
    (the rays' directions K⁻¹(u, v, 1) rotated into camera a's frame)."""
    T_ab = invert_transform(T_world_cam_a) @ T_world_cam_b  # camera b in camera a's frame
    Kinv = np.linalg.inv(K)
    d_a = np.c_[uv_a, np.ones(len(uv_a))] @ Kinv.T
    d_b = (np.c_[uv_b, np.ones(len(uv_b))] @ Kinv.T) @ T_ab[:3, :3].T
    o_b = T_ab[:3, 3]
    # minimise ‖s d_a − (o_b + r d_b)‖ over s, r per point
    aa, bb, ab = (d_a * d_a).sum(1), (d_b * d_b).sum(1), (d_a * d_b).sum(1)
    ao, bo = d_a @ o_b, d_b @ o_b
    det = aa * bb - ab**2
    with np.errstate(invalid="ignore", divide="ignore"):
        s = (bb * ao - ab * bo) / det
        r = (ab * ao - aa * bo) / det
    return 0.5 * (s[:, None] * d_a + (o_b + r[:, None] * d_b))


def parallax_depth(
    image_joints: np.ndarray,
    truth_world: np.ndarray,
    T_world_cam: np.ndarray,
    K: np.ndarray,
    joints: tuple[int, ...] = KNUCKLES,
    max_motion_m: float = 0.005,
    min_baseline_m: float = 0.02,
    min_gap: int = 8,
    max_gap: int = 40,
) -> list[tuple[int, float]]:
    """Depths of a hand that stands still, measured by the camera's own motion: (frame a,
    depth along a's optical axis of the mean of ``joints``) for each frame a that has a later
    frame b (``min_gap``–``max_gap`` frames on) where the recorded hand ``truth_world``
    (T, 21, 3, world frame) moved at most ``max_motion_m`` at every one of ``joints``, the
    camera at least ``min_baseline_m``, and both frames have ``image_joints`` (T, 21, 2, NaN
    where none). The image joints are triangulated (:func:`triangulate`) with the recorded
    camera poses; neither the recorded hand's position nor any hand size enters the depth."""
    image_joints = _check("image joints", image_joints, (21, 2))
    truth_world = _check("recorded keypoints", truth_world, (21, 3))
    index = list(joints)
    have = np.isfinite(image_joints[:, index]).all(axis=(1, 2))
    out = []
    for a in np.flatnonzero(have):
        for b in range(a + min_gap, min(len(have), a + max_gap + 1)):
            if not have[b]:
                continue
            if np.abs(truth_world[b, index] - truth_world[a, index]).max() > max_motion_m:
                continue
            if np.linalg.norm(T_world_cam[b][:3, 3] - T_world_cam[a][:3, 3]) < min_baseline_m:
                continue
            points = triangulate(image_joints[a, index], image_joints[b, index], T_world_cam[a], T_world_cam[b], K)
            out.append((int(a), float(points.mean(axis=0)[2])))
            break
    return out
