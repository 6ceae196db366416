"""Image motion between the frames of a moving-camera video as homographies, from tracked corners.

Direction: the homography ``H`` of (source ``s``, target ``t``) maps pixels of frame ``s`` to
pixels of frame ``t``,

    x_t ~ H x_s,    x = (u, v, 1) homogeneous pixel coordinates (u right, v down),

``~`` meaning equal up to scale, so ``cv2.warpPerspective(frame_s, H, (w, h))`` resamples
frame ``s`` onto frame ``t``'s pixel grid. A homography is exact for a camera that only
rotates (H = K R K⁻¹) and for a plane; it is close for the small head translations of
egocentric video relative to a scene at arm's length.

One fit (:meth:`FrameTracker.fit`):

1. Shi–Tomasi corners of ``s`` (``cv2.goodFeaturesToTrack``) more than ``exclude_margin_px``
   pixels (along x or y) from ``s``'s exclusion mask — the person, who moves on their own,
   so the tracks follow the scene.
2. Pyramidal Lucas–Kanade tracks each corner x_s into ``t``, starting from G x_s, with G
   the guess (identity: start where the corner is).
3. Optionally (``drop_excluded_landings``) tracks ending outside ``t`` or on ``t``'s own
   exclusion mask are dropped.
4. RANSAC fits H to the tracks: a track is an inlier when |x_t − π(H x_s)| ≤ ``ransac_px``,
   π the perspective division.

There is no homography (None) with fewer than ``min_tracks`` corners or surviving tracks, or
fewer than ``min_inliers`` RANSAC inliers.

Distant frames: a large head turn carries the corners out of LK's reach, so the guess for
(s, t) is the chain of frame-to-frame steps H_k (k → k + 1, each fitted with the identity
guess, the identity where that fails):

    s < t:  G = H_{t-1} ··· H_{s+1} H_s          s > t:  G = H_t⁻¹ H_{t+1}⁻¹ ··· H_{s-1}⁻¹

scaled so G[2, 2] = 1, and H is refined by tracking from it (:meth:`FrameTracker.homography`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class TrackerSettings:
    """How corners are picked, tracked and fitted; each caller sets its own."""

    max_corners: int = 400  # Shi–Tomasi corners per frame, strongest first
    corner_quality: float = 0.01  # weakest corner kept, as a fraction of the strongest corner's score
    corner_spacing_px: float = 6.0  # corners at least this far apart
    exclude_margin_px: int = 6  # no corner within this many pixels (square) of the exclusion mask
    window_px: int = 21  # side of the Lucas–Kanade window
    pyramid_levels: int = 3  # Lucas–Kanade pyramid levels above full resolution
    ransac_px: float = 1.5  # RANSAC reprojection threshold
    ransac_max_iters: int = 2000  # RANSAC iterations at most (OpenCV's default); fewer when the inliers are many
    min_tracks: int = 8  # fewer corners, or tracks after filtering: no homography
    min_inliers: int = 0  # fewer RANSAC inliers: no homography
    drop_excluded_landings: bool = False  # drop tracks ending outside the target or on its exclusion mask


class FrameTracker:
    """Homographies x_t ~ H x_s between the frames of one video (see the module docstring).

    ``grey``: T grey (h, w) uint8 frames; ``exclude``: (T, h, w) bool, per frame the pixels
    whose motion is not the camera's (the person). Corners and frame-to-frame steps are
    computed once, on first use.
    """

    def __init__(self, grey: Sequence[np.ndarray] | np.ndarray, exclude: np.ndarray, settings: TrackerSettings) -> None:
        self.grey, self.exclude, self.settings = grey, exclude, settings
        self._corners: dict[int, np.ndarray | None] = {}
        self._steps: dict[int, np.ndarray] = {}

    def corners(self, frame: int) -> np.ndarray | None:
        """(N, 1, 2) float32 Shi–Tomasi corners of ``frame`` away from its exclusion mask."""
        if frame not in self._corners:
            s = self.settings
            size = 2 * s.exclude_margin_px + 1
            near = cv2.dilate(self.exclude[frame].astype(np.uint8), np.ones((size, size), np.uint8))
            allowed = (near == 0).astype(np.uint8)
            self._corners[frame] = cv2.goodFeaturesToTrack(
                self.grey[frame], s.max_corners, s.corner_quality, s.corner_spacing_px, mask=allowed
            )
        return self._corners[frame]

    def fit(self, source: int, target: int, guess: np.ndarray) -> np.ndarray | None:
        """H with x_target ~ H x_source from corners of ``source`` tracked into ``target``
        starting at ``guess`` (3×3, same direction); None when too few tracks agree."""
        s = self.settings
        points = self.corners(source)
        if points is None or len(points) < s.min_tracks:
            return None
        start = cv2.perspectiveTransform(points, guess).astype(np.float32)
        tracked, status, _ = cv2.calcOpticalFlowPyrLK(
            self.grey[source],
            self.grey[target],
            points,
            start,
            winSize=(s.window_px, s.window_px),
            maxLevel=s.pyramid_levels,
            flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
        )
        keep = np.flatnonzero(status[:, 0] == 1)
        if s.drop_excluded_landings:
            px = tracked[keep, 0].round().astype(int)
            height, width = self.exclude[target].shape
            inside = (px[:, 0] >= 0) & (px[:, 0] < width) & (px[:, 1] >= 0) & (px[:, 1] < height)
            keep, px = keep[inside], px[inside]
            keep = keep[~self.exclude[target][px[:, 1], px[:, 0]]]
        if len(keep) < s.min_tracks:
            return None
        H, inliers = cv2.findHomography(
            points[keep], tracked[keep], cv2.RANSAC, s.ransac_px, maxIters=s.ransac_max_iters
        )
        if H is None or inliers.sum() < s.min_inliers:
            return None
        return H

    def step(self, frame: int) -> np.ndarray:
        """H from ``frame`` to ``frame + 1``, tracked from the identity (identity when that fails)."""
        if frame not in self._steps:
            H = self.fit(frame, frame + 1, np.eye(3))
            self._steps[frame] = np.eye(3) if H is None else H
        return self._steps[frame]

    def chained(self, source: int, target: int) -> np.ndarray:
        """The chain of frame-to-frame steps from ``source`` to ``target``, G[2, 2] = 1."""
        G = np.eye(3)
        if source < target:
            for k in range(source, target):
                G = self.step(k) @ G
        else:
            for k in range(target, source):
                G = G @ np.linalg.inv(self.step(k))
        return G / G[2, 2]

    def homography(self, source: int, target: int) -> np.ndarray | None:
        """H with x_target ~ H x_source, tracked from the chained guess; None when too few
        tracks agree (:meth:`chained` is then the best estimate there is)."""
        return self.fit(source, target, self.chained(source, target))
