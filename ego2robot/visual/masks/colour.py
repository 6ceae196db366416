"""The colour model: a smoothed 3-D RGB histogram posterior P(person | colour), learnt per episode.

Step 4 of the built-in segmenter; the corridors' skin models (:mod:`ego2robot.visual.masks.corridors`)
use the same two functions at fewer bins.
"""

from __future__ import annotations

import numpy as np


def colour_index(frames: np.ndarray, bins: int) -> np.ndarray:
    """Histogram bin of every pixel: RGB quantised to ``bins`` levels per channel."""
    q = (frames.astype(np.int32) * bins) >> 8
    return (q[..., 0] * bins + q[..., 1]) * bins + q[..., 2]


def colour_posterior(index: np.ndarray, person: np.ndarray, scene: np.ndarray, bins: int) -> np.ndarray:
    """Lookup table bin → P(person | colour) from the labelled pixels, with the histograms
    smoothed by one bin (neighbouring colours are alike; shading shifts them) and equal
    priors (the label counts say nothing about the per-frame proportions)."""
    from scipy.ndimage import gaussian_filter

    size = bins**3
    hp = np.bincount(index[person], minlength=size).reshape(bins, bins, bins).astype(float)
    hs = np.bincount(index[scene], minlength=size).reshape(bins, bins, bins).astype(float)
    hp = gaussian_filter(hp, 1.0) / max(hp.sum(), 1.0)
    hs = gaussian_filter(hs, 1.0) / max(hs.sum(), 1.0)
    eps = 1e-7
    return ((hp + eps) / (hp + hs + 2 * eps)).ravel()
