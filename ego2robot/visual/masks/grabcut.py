"""Per-frame GrabCut from a label map (step 5 of the built-in segmenter), reseeded so a frame's
mask depends on the frame alone."""

from __future__ import annotations

import cv2
import numpy as np

from ego2robot.visual.masks.settings import BuiltinSegmenterSettings

GRABCUT_RNG_SEED = 0  # OpenCV RNG seed before each GrabCut (see grabcut)


def grabcut(frame: np.ndarray, labels: np.ndarray, iterations: int) -> np.ndarray:
    """GrabCut from an initial GC_* label map; (h, w) bool of (probable) foreground."""
    if not ((labels == cv2.GC_FGD) | (labels == cv2.GC_PR_FGD)).any():
        return np.zeros(labels.shape, bool)
    if not ((labels == cv2.GC_BGD) | (labels == cv2.GC_PR_BGD)).any():
        return np.ones(labels.shape, bool)
    # Only the box around the undecided pixels matters (the rest is definite background),
    # plus a margin of definite background for GrabCut's background model: a crop is faster.
    ys, xs = np.nonzero(labels != cv2.GC_BGD)
    margin = 8
    y0, y1 = max(ys.min() - margin, 0), min(ys.max() + margin + 1, labels.shape[0])
    x0, x1 = max(xs.min() - margin, 0), min(xs.max() + margin + 1, labels.shape[1])
    crop = labels[y0:y1, x0:x1].copy()
    if not ((crop == cv2.GC_BGD) | (crop == cv2.GC_PR_BGD)).any():
        out = np.zeros(labels.shape, bool)  # nothing to learn a background from
        out[y0:y1, x0:x1] = True
        return out
    bgd, fgd = np.zeros((1, 65)), np.zeros((1, 65))
    image = cv2.cvtColor(np.ascontiguousarray(frame[y0:y1, x0:x1]), cv2.COLOR_RGB2BGR)
    # GrabCut seeds its colour models by k-means from OpenCV's per-thread RNG, whose state
    # would otherwise carry over from every earlier call in the process: reseed, so a
    # frame's mask depends on the frame alone (not on which episodes this process ran before).
    cv2.setRNGSeed(GRABCUT_RNG_SEED)
    cv2.grabCut(image, crop, None, bgd, fgd, iterations, cv2.GC_INIT_WITH_MASK)
    out = np.zeros(labels.shape, bool)
    out[y0:y1, x0:x1] = (crop == cv2.GC_FGD) | (crop == cv2.GC_PR_FGD)
    return out


def keep_touching(mask: np.ndarray, seed: np.ndarray) -> np.ndarray:
    """Connected components of ``mask`` that overlap ``seed``."""
    _, labels = cv2.connectedComponents(mask.astype(np.uint8))
    keep = np.unique(labels[mask & seed])
    return np.isin(labels, keep[keep > 0])


def segment_frame(
    frame: np.ndarray,
    seeds: np.ndarray,
    region: np.ndarray,
    diff: np.ndarray,
    colour: np.ndarray,
    prior: np.ndarray,
    cfg: BuiltinSegmenterSettings,
) -> np.ndarray:
    """One frame's person mask: GrabCut inside ``region`` seeded by ``seeds`` (certain
    person: bones, confident prior), motion, the colour posterior ``colour`` (h, w) and the
    person prior ``prior`` (h, w); only the components that touch the seeds are kept."""
    if not seeds.any():
        return np.zeros(seeds.shape, bool)
    labels = np.full(seeds.shape, cv2.GC_BGD, np.uint8)
    labels[region] = cv2.GC_PR_BGD
    likely = region & ((diff > cfg.motion_weak) | (colour > cfg.colour_prob) | (prior > cfg.prior_probable))
    labels[likely] = cv2.GC_PR_FGD
    labels[(region & (diff > cfg.motion_strong) & (colour > 0.5 * cfg.colour_prob)) | seeds] = cv2.GC_FGD
    return keep_touching(grabcut(frame, labels, cfg.grabcut_iterations), seeds)
