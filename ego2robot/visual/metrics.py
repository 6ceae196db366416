"""The figures the visual stages are judged by: mask IoU against ground truth, PSNR of a fill
(``benchmarks/visual.py``, ``metrics/visual.json``)."""

from __future__ import annotations

import numpy as np


def mask_iou(predicted: np.ndarray, truth: np.ndarray) -> float:
    """|P ∩ G| / |P ∪ G| of two boolean masks (1 when both are empty): how well a person
    mask matches the ground truth (benchmarks/visual.py, ``metrics/visual.json``)."""
    union = np.logical_or(predicted, truth).sum()
    return float(np.logical_and(predicted, truth).sum() / union) if union else 1.0


def psnr(a: np.ndarray, b: np.ndarray, where: np.ndarray) -> float:
    """Peak signal-to-noise ratio (dB, peak 255) between uint8 images on ``where``."""
    diff = a[where].astype(np.float64) - b[where].astype(np.float64)
    mse = float(np.mean(diff**2)) if diff.size else 0.0
    return float("inf") if mse == 0 else 10.0 * np.log10(255.0**2 / mse)
