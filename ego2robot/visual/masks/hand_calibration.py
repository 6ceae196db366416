"""Recorded hands drawn where the picture shows them (masks stage, sources that record hands).

A dataset's hands come from its own tracker (EgoDex: the headset's hand tracking), and its
camera model need not put them on the hands in its video: projected through EgoDex's K,
its hands are 1.1–1.4 × as large as the hands in the picture, their wrists 2–5 cm down the
forearm (apple/ml-egodex#9; docs/path-b.md, "Judged against EgoDex's mocap"). The
segmenter draws the recorded bones as certain person, so a hand drawn too large takes
what the hand holds with it. Per frame and hand, the 2D similarity without rotation that
puts the recorded joints on the landmarker's,

    u ↦ s (u − ā) + b̄,   s = sqrt(Σ ‖b − b̄‖² / Σ ‖a − ā‖²),

(ā, b̄ the centroids of the recorded and the detected joints past the wrist, whose
definition differs between skeletons; s the ratio of their sizes) is applied to the
recorded keypoints *in the image only*: each keypoint keeps its depth and moves along it
to the new pixel,
X' = z K⁻¹ (A π(X), 1). The arm chain moves by the map's translation at the wrist. Frames
where the landmarker gives no matching hand take the map of the fitted frames nearest in
time (:func:`fill_missing_maps`: their scale and their shift of the hand's centroid,
interpolated between the one before and the one after, held past the first and the last);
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
    # The ratio of the two hands' sizes, not the least-squares scale Σ (a − ā)·(b − b̄) / Σ ‖a − ā‖²:
    # that one shrinks by the cosine of any turn between the two skeletons and with every
    # joint the two disagree on (a thumb the landmarker misplaces), and the segmenter then
    # draws the hand too small and leaves its fingertips out of the mask (EgoDex
    # basic_pick_and_place/1, right hand entering at the border: 0.48 where the sizes give 0.74).
    s = float(np.sqrt(((b - cb) ** 2).sum() / max(((a - ca) ** 2).sum(), 1e-18)))
    return np.array([[s, 0.0, cb[0] - s * ca[0]], [0.0, s, cb[1] - s * ca[1]], [0.0, 0.0, 1.0]])


def recorded_centroids(recorded_cam: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(T, 2): the projected centroid of each frame's recorded joints past the wrist, NaN
    where the hand is not in front of the camera."""
    out = np.full((len(recorded_cam), 2), np.nan)
    for t, keypoints in enumerate(recorded_cam):
        if np.isfinite(keypoints).all() and (keypoints[:, 2] > 0).all():
            out[t] = project(keypoints, K)[1:].mean(axis=0)
    return out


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


def fill_missing_maps(maps: list[np.ndarray | None], centroids_uv: np.ndarray) -> np.ndarray:
    """(T, 3, 3): ``maps`` (per frame a 3×3 map, or None where none was fitted) with each gap
    filled from the fitted frames nearest in time. ``centroids_uv`` (T, 2) is the recorded
    hand's projected centroid ā_t (joints past the wrist) in every frame.

    A map is carried as what it does to the hand, not as a matrix: its scale s and the shift
    d = A(ā) − ā of the hand's centroid. Both are interpolated linearly between the last
    fitted frame before a gap and the first after (held before the first and after the
    last), and frame t's map is rebuilt about its own centroid, u ↦ s (u − ā_t) + ā_t + d.
    A matrix held as it is scales about the image origin, so a hand that has moved by Δ
    since the fitted frame lands (1 − s) Δ off.

    EgoDex's projection error follows the hand (its depth, its pose), so a neighbouring
    frame's map fits better than the episode's median one: on ``basic_pick_and_place/1``
    the landmarker misses the right hand for its first 13 frames, where it enters at the
    border; the median map drew it well above the real hand (20–40 px by eye), the held
    matrix of frame 13 still visibly off, and the masks left its fingers out
    (docs/visual.md).
    Identities where no frame was fitted."""
    T = len(maps)
    centroids_uv = np.asarray(centroids_uv, float)
    if centroids_uv.shape != (T, 2):
        raise ShapeError("hand centroids", f"({T}, 2)", centroids_uv.shape)
    fitted = [t for t, A in enumerate(maps) if A is not None and np.isfinite(centroids_uv[t]).all()]
    if not fitted:
        return np.tile(np.eye(3), (T, 1, 1))
    scale = np.array([maps[t][0, 0] for t in fitted])
    shift = np.stack([maps[t][:2, :2] @ centroids_uv[t] + maps[t][:2, 2] - centroids_uv[t] for t in fitted])
    frames = np.arange(T)
    s = np.interp(frames, fitted, scale)  # np.interp holds the end values
    d = np.stack([np.interp(frames, fitted, shift[:, k]) for k in range(2)], axis=1)
    centre = np.where(np.isfinite(centroids_uv), centroids_uv, 0.0)
    out = np.tile(np.eye(3), (T, 1, 1))
    out[:, 0, 0] = out[:, 1, 1] = s
    out[:, :2, 2] = centre + d - s[:, None] * centre
    for t in fitted:
        out[t] = maps[t]  # a fitted frame keeps its own map
    return out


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
    found = sum(A is not None for A in maps)
    if not T:
        return np.zeros((0, 3, 3)), 0
    return fill_missing_maps(maps, recorded_centroids(recorded_cam, K)), found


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
