"""Masks carried by optical flow into the frames without seeds, or where one hand is lost.

Each step warps the mask by DIS optical flow and refines it by GrabCut
(:mod:`ego2robot.visual.masks.grabcut`); forward and backward results are united
(:func:`propagate_masks`).
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from ego2robot.visual.masks.grabcut import grabcut, keep_touching
from ego2robot.visual.masks.settings import BuiltinSegmenterSettings


def warp_mask(mask: np.ndarray, flow: np.ndarray) -> np.ndarray:
    """``mask`` (of frame s) carried into frame t by the flow t → s ((h, w, 2), pixels):
    m_t(x) = m_s(x + flow(x))."""
    h, w = mask.shape
    grid = np.mgrid[0:h, 0:w].astype(np.float32)
    mx, my = grid[1] + flow[..., 0], grid[0] + flow[..., 1]
    return cv2.remap(mask.astype(np.float32), mx, my, cv2.INTER_LINEAR, borderValue=0) > 0.5


class _Carrier:
    """One step of mask propagation: a mask of frame ``previous`` carried into frame ``t`` by
    DIS optical flow and refined there by GrabCut (the carried mask eroded is certain, the
    mask itself probable, a band around it possible; moving pixels of the person's colour in
    the band probable too)."""

    def __init__(
        self, frames: np.ndarray, diffs: np.ndarray, colour: Callable[[int], np.ndarray], cfg: BuiltinSegmenterSettings
    ) -> None:
        self.frames, self.diffs, self.colour, self.cfg = frames, diffs, colour, cfg
        self._grey: dict[int, np.ndarray] = {}
        self.dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_FAST)
        radius = max(2, round(0.04 * min(frames.shape[1:3])))
        self.band = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
        self.core = np.ones((5, 5), np.uint8)

    def grey(self, t: int) -> np.ndarray:
        if t not in self._grey:
            self._grey[t] = cv2.cvtColor(self.frames[t], cv2.COLOR_RGB2GRAY)
        return self._grey[t]

    def __call__(self, carried: np.ndarray, previous: int, t: int) -> np.ndarray:
        cfg = self.cfg
        flow = self.dis.calc(self.grey(t), self.grey(previous), None)
        predicted = warp_mask(carried, flow).astype(np.uint8)
        certain = cv2.erode(predicted, self.core) > 0
        if not certain.any():
            return np.zeros_like(carried)
        labels = np.full(predicted.shape, cv2.GC_BGD, np.uint8)
        labels[cv2.dilate(predicted, self.band) > 0] = cv2.GC_PR_BGD
        labels[
            (predicted > 0)
            | ((labels == cv2.GC_PR_BGD) & (self.colour(t) > cfg.colour_prob) & (self.diffs[t] > cfg.motion_weak))
        ] = cv2.GC_PR_FGD
        labels[certain] = cv2.GC_FGD
        return keep_touching(grabcut(self.frames[t], labels, cfg.grabcut_iterations), certain)


def _carry(
    out: np.ndarray, start: Callable[[int], np.ndarray | None], into: np.ndarray, limit: int, step: _Carrier
) -> None:
    """Forward and backward over the frames: where ``start(t)`` gives a mask the chain
    restarts from it; through the frames ``into`` marks it is carried (``step``) for at most
    ``limit`` frames and united into ``out``; any other frame ends the chain."""
    T = len(out)
    for order in (range(T), range(T - 1, -1, -1)):
        carried, age, previous = None, 0, 0
        for t in order:
            begin = start(t)
            if begin is not None:
                carried, age, previous = begin, 0, t
                continue
            if not into[t] or carried is None or not carried.any() or age >= limit:
                carried = None
                continue
            mask = step(carried, previous, t)
            out[t] |= mask
            carried, age, previous = mask, age + 1, t


def propagate_masks(
    frames: np.ndarray,
    masks: np.ndarray,
    seeded: np.ndarray,
    diffs: np.ndarray,
    colour: Callable[[int], np.ndarray],
    cfg: BuiltinSegmenterSettings,
    hand_bones: dict[str, np.ndarray] | None = None,
) -> np.ndarray:
    """Masks carried by optical flow, one frame at a time, each step refined by GrabCut
    (:class:`_Carrier`); forward and backward results are united. A hand the landmarker loses
    keeps its arm masked:

    - into the frames without seeds (no tracked hand, no trusted prior), the whole mask of the
      nearest seeded frame, for at most ``propagate_frames`` frames;
    - into the frames where one hand is lost while another is still tracked, that hand's own
      mask (the components touching its bones ``hand_bones[side]``, (T, h, w) bool) from the
      nearest frame that tracks it, for at most ``lost_hand_carry_frames``. Without this a hand
      resting still while the landmarker finds only the other one (kitchen clip 012, 013, 018)
      stays in the frame, and the fill copies it from there into the frames where it is masked.
      Such a hand rests: on the kitchen clip it is up to 24 frames from the nearest frame that
      tracks it, hence the longer limit. A carried mask the frame does not support still dies
      away, since each step keeps only its eroded core certain.

    ``colour``: t → (h, w) colour posterior of frame t (looked up per frame: the whole
    chunk's would be T × h × w float64); ``seeded``: (T,) frames segmented from seeds."""
    T = len(frames)
    if max(cfg.propagate_frames, cfg.lost_hand_carry_frames) <= 0 or not seeded.any():
        return masks
    out = masks.copy()
    step = _Carrier(frames, diffs, colour, cfg)
    if cfg.propagate_frames > 0 and not seeded.all():
        _carry(out, lambda t: masks[t] if seeded[t] else None, ~seeded, cfg.propagate_frames, step)
    tracked = {side: b.reshape(T, -1).any(axis=1) for side, b in (hand_bones or {}).items()}
    hands_tracked = sum(tracked.values(), np.zeros(T, int))  # per frame
    for side, bones in (hand_bones or {}).items():
        found = tracked[side]
        lost = ~found & (hands_tracked > found)  # this hand lost, another one tracked
        if cfg.lost_hand_carry_frames > 0 and found.any() and lost.any():
            _carry(
                out,
                lambda t, bones=bones, found=found: keep_touching(masks[t], bones[t]) if found[t] else None,
                lost,
                cfg.lost_hand_carry_frames,
                step,
            )
    return out
