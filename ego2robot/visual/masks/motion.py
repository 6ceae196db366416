"""Camera-compensated motion: how much each pixel differs from the background the other frames show.

Step 2 of the built-in segmenter. The head camera moves, so every frame ``t`` gets a
background estimate: the frames ``t ± offsets`` are warped onto it by a homography
(:mod:`ego2robot.visual.homography`) and the per-pixel median is taken. ``diff`` = the
largest absolute RGB difference of frame ``t`` to that background.
"""

from __future__ import annotations

import cv2
import numpy as np

from ego2robot.visual.homography import FrameTracker, TrackerSettings

# Step 2's homographies: corners 7 px (a 15 × 15 square) clear of the bones, a fit from 8 tracks.
MOTION_TRACKER = TrackerSettings(max_corners=400, exclude_margin_px=7, ransac_px=1.5, min_tracks=8, min_inliers=0)


def motion_maps(frames: np.ndarray, person_prior: np.ndarray, offsets: tuple[int, ...]) -> np.ndarray:
    """(T, h, w) float32 ``diff``: largest absolute RGB difference of each frame to the
    median of the frames ``t ± offsets`` warped onto it (camera motion compensated). Pixels
    no warped frame reaches get 0."""
    T, h, w = frames.shape[:3]
    grey = [cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in frames]
    tracker = FrameTracker(grey, person_prior, MOTION_TRACKER)
    ones = np.ones((h, w), np.uint8)
    diffs = np.zeros((T, h, w), np.float32)
    for t in range(T):
        warped = []
        for s in sorted({t - o for o in offsets} | {t + o for o in offsets}):
            if s < 0 or s >= T:
                continue
            H = tracker.homography(s, t)
            if H is None:  # too few tracks: the chain of frame-to-frame steps
                H = tracker.chained(s, t)
            image = cv2.warpPerspective(frames[s], H, (w, h)).astype(np.float32)
            image[cv2.warpPerspective(ones, H, (w, h)) == 0] = np.nan
            warped.append(image)
        if not warped:
            continue
        background = nan_median(np.stack(warped))
        delta = np.abs(frames[t].astype(np.float32) - background).max(axis=2)
        diffs[t] = np.where(np.isfinite(delta), delta, 0.0)
    return diffs


def nan_median(stack: np.ndarray) -> np.ndarray:
    """Median over axis 0 ignoring NaN (NaN where all are NaN). Sorting puts NaN last, so
    the median of the n finite values sits at ranks (n-1)//2 and n//2 — much faster than
    ``np.nanmedian`` on a short axis."""
    ordered = np.sort(stack, axis=0)
    n = np.isfinite(stack).sum(axis=0)
    lo = np.take_along_axis(ordered, np.maximum(n - 1, 0)[None] // 2, axis=0)[0]
    hi = np.take_along_axis(ordered, (n // 2)[None], axis=0)[0] if len(stack) > 1 else lo
    hi = np.where(n > 1, hi, lo)
    return np.where(n > 0, 0.5 * (lo + hi), np.nan)
