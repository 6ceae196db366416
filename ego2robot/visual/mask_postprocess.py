"""App. A.4 post-processing of per-frame arm masks: the paper's three steps, then one of ours.

Segmentation runs in chunks of 400 frames overlapping by 50; the overlapping frames of two
chunks are merged by bitwise OR (:func:`merge_chunks`). Then, in order:

(i)   gaps of ≤ 3 frames (empty masks between non-empty ones) are filled by interpolating
      the neighbouring masks as shapes — their signed distance fields are blended linearly
      in time and thresholded at zero — not by averaging pixels (:func:`fill_gaps`);
(ii)  frames whose mask area is below 50 % of the local median (window 11) are replaced by
      the nearest valid mask (:func:`replace_small`); with ``keep_own_pixels`` (our default,
      not the paper's) the frame keeps its own pixels as well, united with that mask: what
      the segmenter found in a frame, such as a recorded arm drawn as certain person, is
      never dropped for a neighbour's shape, which lies where the arm was, not where it is;
(iii) a morphological close with a 5 × 5 elliptical kernel (:func:`close`);
(iv)  not from the paper: a temporal close over ``temporal_close_frames`` either side
      (:func:`temporal_close`). A pixel masked in one of the k frames before and in one of
      the k frames after is masked now: a forearm the segmenter drops for a frame or two
      is otherwise a person-free source for the fill, which copies it into its neighbours
      as a ghost arm (kitchen 004; docs/visual.md).
"""

from __future__ import annotations

from collections import deque

import cv2
import numpy as np
from scipy.ndimage import distance_transform_edt, median_filter

from ego2robot.errors import ConfigError, ShapeError


def chunk_ranges(num_frames: int, chunk: int = 400, overlap: int = 50) -> list[tuple[int, int]]:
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


def merge_chunks(num_frames: int, chunks: list[tuple[int, np.ndarray]]) -> np.ndarray:
    """OR together per-chunk masks ``(start, (n, H, W) bool)`` into one (T, H, W) stack."""
    first = chunks[0][1]
    out = np.zeros((num_frames, *first.shape[1:]), bool)
    for start, masks in chunks:
        out[start : start + len(masks)] |= masks.astype(bool)
    return out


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


def fill_gaps(masks: np.ndarray, max_gap: int = 3) -> np.ndarray:
    """(i): fill runs of ≤ ``max_gap`` empty frames between non-empty ones by shape
    interpolation of the two neighbouring masks."""
    masks = np.asarray(masks, bool).copy()
    if masks.ndim != 3:
        raise ShapeError("masks", "(T, H, W)", masks.shape)
    present = masks.reshape(len(masks), -1).any(axis=1)
    for start, end in short_gaps(present, max_gap):
        before, after = signed_distance(masks[start - 1]), signed_distance(masks[end])
        for k in range(start, end):
            w = (k - start + 1) / (end - start + 1)
            masks[k] = (1 - w) * before + w * after > 0
    return masks


def replace_small(masks: np.ndarray, ratio: float = 0.5, window: int = 11, keep_own: bool = False) -> np.ndarray:
    """(ii): frames with area < ``ratio`` × the local median area (``window`` frames) take
    the nearest frame's mask that passes (united with their own with ``keep_own``)."""
    masks = np.asarray(masks, bool)
    area = masks.reshape(len(masks), -1).sum(axis=1).astype(float)
    local = median_filter(area, size=window, mode="nearest")
    ok = area >= ratio * local
    if ok.all() or not ok.any():
        return masks.copy()
    good = np.flatnonzero(ok)
    out = masks.copy()
    for t in np.flatnonzero(~ok):
        out[t] = masks[good[np.argmin(np.abs(good - t))]] | (masks[t] if keep_own else False)
    return out


# params.yaml's masks.postprocess.close_kernel_shape → OpenCV's structuring element
KERNEL_SHAPES = {"ellipse": cv2.MORPH_ELLIPSE, "rect": cv2.MORPH_RECT, "cross": cv2.MORPH_CROSS}


def close_element(kernel: int, shape: str) -> np.ndarray:
    """The (iii) close's ``kernel``×``kernel`` structuring element of ``shape`` (a key of
    :data:`KERNEL_SHAPES`; A.4 uses an ellipse); an unknown shape is a ConfigError."""
    if shape not in KERNEL_SHAPES:
        raise ConfigError("masks.postprocess.close_kernel_shape", f"{shape!r} is not one of {sorted(KERNEL_SHAPES)}")
    return cv2.getStructuringElement(KERNEL_SHAPES[shape], (kernel, kernel))


def close(masks: np.ndarray, kernel: int, shape: str) -> np.ndarray:
    """(iii): morphological close of every frame with a ``kernel``×``kernel`` element of
    ``shape`` (:func:`close_element`)."""
    element = close_element(kernel, shape)
    return np.stack([cv2.morphologyEx(m.astype(np.uint8), cv2.MORPH_CLOSE, element) > 0 for m in masks])


def temporal_close(masks: np.ndarray, frames: int) -> np.ndarray:
    """(iv): m'_t = m_t ∪ ((m_{t−k} ∪ … ∪ m_{t−1}) ∩ (m_{t+1} ∪ … ∪ m_{t+k})), k = ``frames``,
    from the masks as given (no step sees another's result). An edge that moves one way
    never satisfies both sides, so a moving arm does not grow; a pixel the arm covers
    before and after but the mask misses now is added. The first and last frame have no
    side to close with and stay as they are."""
    out = masks.copy()
    if frames <= 0:
        return out
    for t in range(1, len(masks) - 1):
        out[t] |= masks[max(0, t - frames) : t].any(axis=0) & masks[t + 1 : t + 1 + frames].any(axis=0)
    return out


def postprocess(masks: np.ndarray, params: dict) -> np.ndarray:
    """(i) → (ii) → (iii) → (iv) with ``params`` = params.yaml's ``masks.postprocess``."""
    masks = fill_gaps(masks, params["max_gap_fill_frames"])
    masks = replace_small(masks, params["min_area_ratio"], params["median_window_frames"], params["keep_own_pixels"])
    masks = close(masks, params["close_kernel_px"], params["close_kernel_shape"])
    return temporal_close(masks, params["temporal_close_frames"])


def postprocess_packed(bits: np.ndarray, width: int, params: dict) -> np.ndarray:
    """:func:`postprocess` on bit-packed masks ((T, H, ⌈W/8⌉) uint8, as
    :func:`ego2robot.io.visual.pack` makes them), in place and one frame at a time, so a long
    episode never holds its masks unpacked. The result equals :func:`postprocess`'s, packed:
    (i) and (ii) only rewrite frames from unmodified neighbours, (iii) is per frame."""
    if bits.ndim != 3 or bits.dtype != np.uint8:
        raise ShapeError("mask bits", "(T, H, ⌈W/8⌉) uint8", bits.shape)

    def frame(t: int) -> np.ndarray:
        return np.unpackbits(bits[t], axis=-1, count=width).astype(bool)

    def store(t: int, mask: np.ndarray) -> None:
        bits[t] = np.packbits(mask, axis=-1)

    # (i) gaps of ≤ max_gap empty frames (packbits pads with zeros: any set byte = non-empty)
    present = bits.reshape(len(bits), -1).any(axis=1)
    for start, end in short_gaps(present, params["max_gap_fill_frames"]):
        before, after = signed_distance(frame(start - 1)), signed_distance(frame(end))
        for k in range(start, end):
            w = (k - start + 1) / (end - start + 1)
            store(k, (1 - w) * before + w * after > 0)
    # (ii) small frames take the nearest passing frame's mask, with their own pixels if
    # keep_own_pixels (passing frames are not rewritten, so the order does not matter)
    area = np.bitwise_count(bits.reshape(len(bits), -1)).sum(axis=1).astype(float)
    local = median_filter(area, size=params["median_window_frames"], mode="nearest")
    ok = area >= params["min_area_ratio"] * local
    if ok.any() and not ok.all():
        good = np.flatnonzero(ok)
        for t in np.flatnonzero(~ok):
            nearest = bits[good[np.argmin(np.abs(good - t))]]
            bits[t] = nearest | bits[t] if params["keep_own_pixels"] else nearest
    # (iii) close, frame by frame
    element = close_element(params["close_kernel_px"], params["close_kernel_shape"])
    for t in range(len(bits)):
        store(t, cv2.morphologyEx(frame(t).astype(np.uint8), cv2.MORPH_CLOSE, element) > 0)
    # (iv) temporal close on the packed bits (OR and AND act bit by bit): frames after t are
    # not rewritten yet, the k frames before are kept as they were
    k = params["temporal_close_frames"]
    if k > 0:
        before: deque[np.ndarray] = deque(maxlen=k)
        for t in range(len(bits)):
            own = bits[t].copy()
            if before and t + 1 < len(bits):
                bits[t] |= np.bitwise_or.reduce(np.stack(before), axis=0) & np.bitwise_or.reduce(bits[t + 1 : t + 1 + k], axis=0)
            before.append(own)
    return bits
