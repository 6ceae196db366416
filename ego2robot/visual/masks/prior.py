"""How the built-in segmenter uses the learned person prior (:mod:`ego2robot.visual.person_prior`).

Its per-frame maps (:func:`person_prior_maps`); whether it agrees with the keypoints in a chunk
(:func:`prior_precision`); where it does not, only its components touching a hand
(:func:`attached_prior`); and the regions it opens to GrabCut (:func:`prior_regions`).
"""

from __future__ import annotations

import cv2
import numpy as np

from ego2robot.visual.masks.settings import BuiltinSegmenterSettings


def prior_regions(prior: np.ndarray, cfg: BuiltinSegmenterSettings) -> tuple[np.ndarray, np.ndarray]:
    """(T, h, w) bool ``region`` and ``wide`` from the person prior: where it exceeds
    ``prior_region``, grown by ``region_grow`` (the prior is blurry and misses the dark or
    foreshortened parts of an arm next to what it finds), and twice that for ``wide``."""
    radius = max(1, round(cfg.region_grow * min(prior.shape[1:])))
    near = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    far = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (4 * radius + 1, 4 * radius + 1))
    found = (prior > cfg.prior_region).astype(np.uint8)
    region = np.stack([cv2.dilate(m, near) > 0 for m in found])
    wide = np.stack([cv2.dilate(m, far) > 0 for m in found])
    return region, wide


def prior_precision(prior: np.ndarray, bones: np.ndarray, region: np.ndarray, cfg: BuiltinSegmenterSettings) -> float:
    """Share of the prior's person pixels (> ``prior_probable``) that fall inside the arm
    corridors, over the frames with a drawn hand or arm: how far the prior agrees with the
    keypoints in this chunk. NaN when no frame has both."""
    tracked = bones.reshape(len(bones), -1).any(axis=1)
    found = prior[tracked] > cfg.prior_probable
    total = found.sum()
    return float((found & region[tracked]).sum() / total) if total else float("nan")


def attached_prior(prior: np.ndarray, bones: np.ndarray, cfg: BuiltinSegmenterSettings) -> np.ndarray:
    """(T, h, w) float32: the person prior ``prior`` kept only in its connected components
    above ``prior_probable`` that touch the frame's drawn hand or arm ``bones`` (T, h, w) and
    cover at most ``prior_attached_max_area`` of the frame; 0 elsewhere.

    For a chunk whose prior fails :func:`prior_precision` (it calls the scene a person: kitchen
    017's red tray and floor mat), the prior is still right next to the hand it found, where a
    shadowed forearm has neither the hand's colour nor motion. A component that large is the
    scene the prior merged with the arm (017 frame 12: 93 % of the frame), and propagation
    would carry it into the frames around."""
    out = np.zeros(prior.shape, np.float32)
    limit = cfg.prior_attached_max_area * prior.shape[1] * prior.shape[2]
    for t in np.flatnonzero(bones.reshape(len(bones), -1).any(axis=1)):
        found = prior[t] > cfg.prior_probable
        touch = found & bones[t]
        if not touch.any():
            continue
        _, labels, stats, _ = cv2.connectedComponentsWithStats(found.astype(np.uint8))
        keep = [k for k in np.unique(labels[touch]) if stats[k, cv2.CC_STAT_AREA] <= limit]
        if keep:
            kept = np.isin(labels, keep)
            out[t][kept] = prior[t][kept]
    return out


def person_prior_maps(frames: np.ndarray) -> np.ndarray:
    """(T, h, w) float32 P(person) of each frame (:class:`~ego2robot.visual.person_prior.PersonPrior`)."""
    from ego2robot.visual.person_prior import MASKS_MODEL, PersonPrior

    with PersonPrior(MASKS_MODEL) as prior:
        return np.stack([prior(f) for f in frames]) if len(frames) else np.zeros(frames.shape[:3], np.float32)
