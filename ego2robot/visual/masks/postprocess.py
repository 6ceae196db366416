"""App. A.4 post-processing of per-frame arm masks: the paper's three steps, then one of ours.

Segmentation runs in chunks of 400 frames overlapping by 50 (:func:`chunk_ranges`); the
overlapping frames of two chunks are merged by bitwise OR. Then, in order, on the
bit-packed masks one frame at a time (:func:`postprocess_packed`):

(i)   gaps of ≤ 3 frames (empty masks between non-empty ones) are filled by interpolating
      the neighbouring masks as shapes — their signed distance fields are blended linearly
      in time and thresholded at zero — not by averaging pixels (:func:`signed_distance`);
(ii)  frames whose mask area is below 50 % of the local median (window 11) are replaced by
      the nearest valid mask; with ``keep_own_pixels`` (our default, not the paper's) the
      frame keeps its own pixels as well, united with that mask: what the segmenter found
      in a frame, such as a recorded arm drawn as certain person, is never dropped for a
      neighbour's shape, which lies where the arm was, not where it is;
(iii) a morphological close with a 5 × 5 elliptical kernel (:func:`close_element`);
(iv)  not from the paper: a temporal close over ``temporal_close_frames`` either side,
      m'_t = m_t ∪ ((m_{t−k} ∪ … ∪ m_{t−1}) ∩ (m_{t+1} ∪ … ∪ m_{t+k})), from the masks as
      (iii) left them. A pixel masked in one of the k frames before and in one of the k
      frames after is masked now: a forearm the segmenter drops for a frame or two is
      otherwise a person-free source for the fill, which copies it into its neighbours as a
      ghost arm (kitchen 004; docs/visual.md). An edge that moves one way never satisfies
      both sides, so a moving arm does not grow; the first and last frame stay as they are.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from typing import Any

import cv2
import numpy as np
from scipy.ndimage import distance_transform_edt, median_filter

from ego2robot.errors import ConfigError, ShapeError
from ego2robot.visual.masks.settings import PostprocessSettings, postprocess_settings


def chunk_ranges(num_frames: int, chunk: int, overlap: int) -> list[tuple[int, int]]:
    """[start, end) frame ranges of the segmentation chunks."""
    if chunk <= overlap:
        raise ValueError(f"chunk ({chunk}) must be longer than its overlap ({overlap})")
    ranges, start = [], 0
    while True:
        end = min(start + chunk, num_frames)
        ranges.append((start, end))
        if end >= num_frames:
            return ranges
        start = end - overlap


def signed_distance(mask: np.ndarray) -> np.ndarray:
    """Positive inside, negative outside, in pixels (0 on neither side of an empty mask)."""
    if not mask.any():
        return np.full(mask.shape, -1e6)
    inside = distance_transform_edt(mask)
    outside = distance_transform_edt(~mask)
    return inside - outside


def short_gaps(present: np.ndarray, max_gap: int) -> list[tuple[int, int]]:
    """[start, end) of the runs of at most ``max_gap`` frames without a mask that have a
    mask on both sides."""
    gaps, t, n = [], 0, len(present)
    while t < n:
        if present[t]:
            t += 1
            continue
        start = t
        while t < n and not present[t]:
            t += 1
        if start > 0 and t < n and t - start <= max_gap:
            gaps.append((start, t))
    return gaps


# params.yaml's masks.postprocess.close_kernel_shape → OpenCV's structuring element
KERNEL_SHAPES = {"ellipse": cv2.MORPH_ELLIPSE, "rect": cv2.MORPH_RECT, "cross": cv2.MORPH_CROSS}


def close_element(kernel: int, shape: str) -> np.ndarray:
    """The (iii) close's ``kernel``×``kernel`` structuring element of ``shape`` (a key of
    :data:`KERNEL_SHAPES`; A.4 uses an ellipse); an unknown shape is a ConfigError."""
    if shape not in KERNEL_SHAPES:
        raise ConfigError("masks.postprocess.close_kernel_shape", f"{shape!r} is not one of {sorted(KERNEL_SHAPES)}")
    return cv2.getStructuringElement(KERNEL_SHAPES[shape], (kernel, kernel))


def postprocess_packed(bits: np.ndarray, width: int, params: PostprocessSettings | Mapping[str, Any]) -> np.ndarray:
    """(i) → (ii) → (iii) → (iv) (the module docstring) with ``params`` = params.yaml's
    ``masks.postprocess``, on bit-packed masks ((T, H, ⌈W/8⌉) uint8, as
    :func:`ego2robot.io.visual.pack` makes them), in place and one frame at a time, so a long
    episode never holds its masks unpacked: (i) and (ii) only rewrite frames from unmodified
    neighbours, (iii) is per frame."""
    if bits.ndim != 3 or bits.dtype != np.uint8:
        raise ShapeError("mask bits", "(T, H, ⌈W/8⌉) uint8", bits.shape)
    params = postprocess_settings(params)

    def frame(t: int) -> np.ndarray:
        return np.unpackbits(bits[t], axis=-1, count=width).astype(bool)

    def store(t: int, mask: np.ndarray) -> None:
        bits[t] = np.packbits(mask, axis=-1)

    # (i) gaps of ≤ max_gap empty frames (packbits pads with zeros: any set byte = non-empty)
    present = bits.reshape(len(bits), -1).any(axis=1)
    for start, end in short_gaps(present, params.max_gap_fill_frames):
        before, after = signed_distance(frame(start - 1)), signed_distance(frame(end))
        for k in range(start, end):
            w = (k - start + 1) / (end - start + 1)
            store(k, (1 - w) * before + w * after > 0)
    # (ii) small frames take the nearest passing frame's mask, with their own pixels if
    # keep_own_pixels (passing frames are not rewritten, so the order does not matter)
    area = np.bitwise_count(bits.reshape(len(bits), -1)).sum(axis=1).astype(float)
    local = median_filter(area, size=params.median_window_frames, mode="nearest")
    ok = area >= params.min_area_ratio * local
    if ok.any() and not ok.all():
        good = np.flatnonzero(ok)
        for t in np.flatnonzero(~ok):
            nearest = bits[good[np.argmin(np.abs(good - t))]]
            bits[t] = nearest | bits[t] if params.keep_own_pixels else nearest
    # (iii) close, frame by frame
    element = close_element(params.close_kernel_px, params.close_kernel_shape)
    for t in range(len(bits)):
        store(t, cv2.morphologyEx(frame(t).astype(np.uint8), cv2.MORPH_CLOSE, element) > 0)
    # (iv) temporal close on the packed bits (OR and AND act bit by bit): frames after t are
    # not rewritten yet, the k frames before are kept as they were
    k = params.temporal_close_frames
    if k > 0:
        before: deque[np.ndarray] = deque(maxlen=k)
        for t in range(len(bits)):
            own = bits[t].copy()
            if before and t + 1 < len(bits):
                bits[t] |= np.bitwise_or.reduce(np.stack(before), axis=0) & np.bitwise_or.reduce(
                    bits[t + 1 : t + 1 + k], axis=0
                )
            before.append(own)
    return bits
