"""Image measures: mask IoU, and PSNR, pooled PSNR and SSIM on a set of pixels (arrays in,
figures out).

The benchmarks compare a fill with a reference only where the fill was made (inside a mask),
so each image measure takes a boolean ``where``. scikit-image is not a dependency and OpenCV's
own measures have no mask (``cv2.PSNR`` is over the whole image, and says 361 dB instead
of infinity for equal images; SSIM is only in the contrib build's ``quality`` module), so
the formulas are written here, on OpenCV's Gaussian blur where a window is needed.
"""

from __future__ import annotations

import cv2
import numpy as np

PEAK = 255.0  # uint8 images
SSIM_WINDOW = 11  # Wang et al. 2004: Gaussian window 11 × 11, σ = 1.5
SSIM_SIGMA = 1.5
SSIM_K = (0.01, 0.03)


def mask_iou(predicted: np.ndarray, truth: np.ndarray) -> float:
    """Intersection over union |P ∩ G| / |P ∪ G| of two boolean masks (1 when both are empty)."""
    union = np.logical_or(predicted, truth).sum()
    return float(np.logical_and(predicted, truth).sum() / union) if union else 1.0


def psnr(a: np.ndarray, b: np.ndarray, where: np.ndarray) -> float:
    """Peak signal-to-noise ratio (dB) between two uint8 images on the pixels of ``where``:

        PSNR = 10 log10(255² / MSE),  MSE = mean over the pixels and channels of (a − b)²

    ``inf`` when the pixels are equal (or ``where`` is empty)."""
    diff = a[where].astype(np.float64) - b[where].astype(np.float64)
    mse = float(np.mean(diff**2)) if diff.size else 0.0
    return float("inf") if mse == 0 else 10.0 * np.log10(PEAK**2 / mse)


def pooled_psnr(squared_errors: list[np.ndarray]) -> float:
    """PSNR (dB, peak 255) of squared errors pooled over several frames: 10 log10(255² / m),
    m the mean of all of them together (not the median of per-frame PSNRs); ``nan`` when
    there are none or they are all zero."""
    squared = np.concatenate([np.ravel(e) for e in squared_errors]) if squared_errors else np.zeros(0)
    if not squared.size or squared.mean() <= 0:
        return float("nan")
    return float(10 * np.log10(PEAK**2 / squared.mean()))


def ssim(a: np.ndarray, b: np.ndarray, where: np.ndarray) -> float:
    """Mean structural similarity (Wang et al. 2004) of two uint8 images over the pixels of
    ``where`` (and the channels): per pixel

        SSIM = (2 μa μb + C1)(2 σab + C2) / ((μa² + μb² + C1)(σa² + σb² + C2))

    with μ, σ², σab the Gaussian-weighted (11 × 11, σ = 1.5) local means, variances and
    covariance, C1 = (0.01 · 255)², C2 = (0.03 · 255)², borders reflected. Computed on the
    bounding box of ``where`` padded by the window's radius (the same values as on the whole
    image, for less work), then averaged over the pixels of ``where``. 1 for equal images."""
    v, u = np.nonzero(where)
    pad = SSIM_WINDOW // 2
    y0, y1 = max(v.min() - pad, 0), min(v.max() + pad + 1, where.shape[0])
    x0, x1 = max(u.min() - pad, 0), min(u.max() + pad + 1, where.shape[1])
    x, y = a[y0:y1, x0:x1].astype(np.float64), b[y0:y1, x0:x1].astype(np.float64)
    c1, c2 = (SSIM_K[0] * PEAK) ** 2, (SSIM_K[1] * PEAK) ** 2

    def blur(image: np.ndarray) -> np.ndarray:
        return cv2.GaussianBlur(image, (SSIM_WINDOW, SSIM_WINDOW), SSIM_SIGMA, borderType=cv2.BORDER_REFLECT)

    mx, my = blur(x), blur(y)
    sxx, syy, sxy = blur(x * x) - mx * mx, blur(y * y) - my * my, blur(x * y) - mx * my
    value = ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx * mx + my * my + c1) * (sxx + syy + c2))
    return float(value[where[y0:y1, x0:x1]].mean())
