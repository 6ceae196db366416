"""Recorded hands drawn where the picture shows them (masks stage, sources that record hands).

A dataset's hands come from its own tracker (EgoDex: the headset's hand tracking), and its
camera model need not put them on the hands in its video: projected through EgoDex's K,
its hands are 1.1–1.4 × as large as the hands in the picture, their wrists 2–5 cm down the
forearm (apple/ml-egodex#9; docs/path-b.md, "Judged against EgoDex's mocap"). The
segmenter draws the recorded bones as certain person, so a hand drawn too large takes
what the hand holds with it. Per frame and hand, the 2D similarity without rotation that
puts the recorded joints on the landmarker's,

    u ↦ s (u − ā) + b̄,   s = Σ (a − ā)·(b − b̄) / Σ ‖a − ā‖²,

(ā, b̄ the centroids of the recorded and the detected joints past the wrist, whose
definition differs between skeletons) is applied to the recorded keypoints *in the image
only*: each keypoint keeps its depth and moves along it to the new pixel,
X' = z K⁻¹ (A π(X), 1). The arm chain moves by the map's translation at the wrist. Frames
where the landmarker gives no matching hand take the median of the hand's other maps;
maps that scale by more than ``max_scale_change`` or shift by more than
``max_shift_hand_sizes`` are mismatches (the landmarker on the other hand, an object) and
are dropped first. Only the segmenter sees the calibrated hands: the actions stay on the
recorded ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ego2robot.errors import ShapeError
from ego2robot.geometry.camera import project
from ego2robot.settings import section


@section("masks.calibrate_recorded_hands")
@dataclass(frozen=True)
class CalibrationSettings:
    """``masks.calibrate_recorded_hands`` in ``params.yaml`` (no defaults: :mod:`ego2robot.settings`)."""

    enabled: bool
    max_scale_change: float
    max_shift_hand_sizes: float


def similarity_map(recorded_uv: np.ndarray, image_uv: np.ndarray) -> np.ndarray:
    """The 3×3 pixel map A (module docstring) from the projected recorded hand (21, 2) to
    the detected one (21, 2), fitted on the joints past the wrist."""
    a, b = np.asarray(recorded_uv, float)[1:], np.asarray(image_uv, float)[1:]
    if a.shape != (20, 2) or b.shape != (20, 2):
        raise ShapeError("hand joints", "(21, 2) each", np.shape(recorded_uv) + np.shape(image_uv))
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    s = float(((a - ca) * (b - cb)).sum() / max(((a - ca) ** 2).sum(), 1e-9))
    return np.array([[s, 0.0, cb[0] - s * ca[0]], [0.0, s, cb[1] - s * ca[1]], [0.0, 0.0, 1.0]])


def translation_map(A: np.ndarray, anchor_uv: np.ndarray) -> np.ndarray:
    """The pure translation that moves ``anchor_uv`` where the map A does."""
    out = np.eye(3)
    out[:2, 2] = A[:2, :2] @ anchor_uv + A[:2, 2] - anchor_uv
    return out


def plausible(A: np.ndarray, recorded_uv: np.ndarray, settings: CalibrationSettings) -> bool:
    """Whether a fitted map is a calibration and not a match to the wrong thing."""
    size = float(np.ptp(recorded_uv, axis=0).max())
    shift = np.linalg.norm(A[:2, :2] @ recorded_uv[1:].mean(axis=0) + A[:2, 2] - recorded_uv[1:].mean(axis=0))
    return abs(A[0, 0] - 1.0) <= settings.max_scale_change and shift <= settings.max_shift_hand_sizes * max(size, 1.0)


def fit_maps(
    recorded_cam: np.ndarray,
    valid: np.ndarray,
    detected: list[list[np.ndarray]],
    K: np.ndarray,
    settings: CalibrationSettings,
) -> tuple[np.ndarray, int]:
    """((T, 3, 3) per-frame maps of one recorded hand, frames fitted from their own
    detection). ``recorded_cam`` (T, 21, 3), ``valid`` (T,), ``detected`` per frame the
    landmarker's (21, 2) hands (each frame's nearest to the recorded projection is tried)."""
    T = len(recorded_cam)
    if recorded_cam.shape != (T, 21, 3):
        raise ShapeError("recorded hand", "(T, 21, 3)", recorded_cam.shape)
    maps: list[np.ndarray | None] = [None] * T
    for t in range(T):
        if (
            not valid[t]
            or not detected[t]
            or not (np.isfinite(recorded_cam[t]).all() and (recorded_cam[t][:, 2] > 0).all())
        ):
            continue
        uv = project(recorded_cam[t], K)
        nearest = min(detected[t], key=lambda d: float(np.median(np.linalg.norm(d - uv, axis=1))))
        A = similarity_map(uv, nearest)
        if plausible(A, uv, settings):
            maps[t] = A
    found = [A for A in maps if A is not None]
    fallback = np.median(np.stack(found), axis=0) if found else np.eye(3)
    return np.stack([A if A is not None else fallback for A in maps]) if T else np.zeros((0, 3, 3)), len(found)


def move_in_image(points_cam: np.ndarray, A: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(..., 3) camera-frame points moved along their depth so that their pixels are A's
    image of their old ones: X' = z K⁻¹ (A π(X), 1); points at z ≤ 0 move by the map's
    translation in normalised coordinates (a pure shift is defined at any depth)."""
    points = np.asarray(points_cam, float)
    out = points.copy()
    z = points[..., 2]
    ahead = z > 1e-9
    if ahead.any():
        uv = project(points[ahead], K)
        moved = uv @ A[:2, :2].T + A[:2, 2]
        out[ahead, 0] = (moved[:, 0] - K[0, 2]) / K[0, 0] * z[ahead]
        out[ahead, 1] = (moved[:, 1] - K[1, 2]) / K[1, 1] * z[ahead]
    behind = ~ahead & np.isfinite(z)
    if behind.any():
        out[behind, 0] += A[0, 2] / K[0, 0] * z[behind]
        out[behind, 1] += A[1, 2] / K[1, 1] * z[behind]
    return out


def calibrate(
    hands: dict[str, dict[str, np.ndarray]],
    arms: dict[str, np.ndarray],
    detected: list[list[np.ndarray]],
    K: np.ndarray,
    settings: CalibrationSettings,
) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, np.ndarray], dict[str, float]]:
    """(hands with calibrated ``keypoints``, arms moved with them, per side the share of its
    valid frames fitted from their own detection). ``hands`` side → {"keypoints" (T, 21, 3),
    "valid" (T,), ...}; ``arms`` side → (T, k, 3) chain ending at the wrist; ``detected`` per
    frame the landmarker's hands (21, 2), each given to the recorded hand it lies nearest."""
    T = len(detected)
    per_side: dict[str, list[list[np.ndarray]]] = {side: [[] for _ in range(T)] for side in hands}
    for t, frame in enumerate(detected):
        for uv in frame:
            distance = {}
            for side, arrays in hands.items():
                kp = arrays["keypoints"][t]
                if arrays["valid"][t] and np.isfinite(kp).all() and (kp[:, 2] > 0).all():
                    distance[side] = float(np.median(np.linalg.norm(project(kp, K) - uv, axis=1)))
            if distance:
                per_side[min(distance, key=distance.get)][t].append(uv)
    out_hands, out_arms, share = {}, dict(arms), {}
    for side, arrays in hands.items():
        maps, fitted = fit_maps(arrays["keypoints"], arrays["valid"], per_side[side], K, settings)
        keypoints = arrays["keypoints"].copy()
        for t in range(T):
            if np.isfinite(keypoints[t]).all():
                keypoints[t] = move_in_image(keypoints[t], maps[t], K)
        out_hands[side] = {**arrays, "keypoints": keypoints}
        if side in arms:
            chain = np.asarray(arms[side], float).copy()
            for t in range(T):
                wrist = arrays["keypoints"][t, 0]
                if np.isfinite(wrist).all() and wrist[2] > 0:
                    chain[t] = move_in_image(chain[t], translation_map(maps[t], project(wrist, K)), K)
            out_arms[side] = chain
        share[side] = fitted / max(int(np.sum(arrays["valid"])), 1)
    return out_hands, out_arms, share
