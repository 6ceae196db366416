"""Feature statistics as ``lerobot.datasets.compute_stats`` makes them: per episode (numeric
features per dimension, the video per channel from exact 256-bin histograms) and aggregated
over episodes (count-weighted mean, pooled variance, min of mins, max of maxes,
count-weighted mean of the quantiles)."""

from __future__ import annotations

from typing import Any

import numpy as np

QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
QUANTILE_KEYS = tuple(f"q{round(q * 100):02d}" for q in QUANTILES)


def vector_stats(values: np.ndarray) -> dict[str, np.ndarray]:
    """min, max, mean, std, count and quantiles per dimension of (n, k) values."""
    values = np.asarray(values, dtype=np.float64)
    stats = {
        "min": values.min(axis=0),
        "max": values.max(axis=0),
        "mean": values.mean(axis=0),
        "std": values.std(axis=0),
        "count": np.array([len(values)], dtype=np.int64),
    }
    quantiles = np.quantile(values, QUANTILES, axis=0)
    stats.update({key: quantiles[i] for i, key in enumerate(QUANTILE_KEYS)})
    return stats


def histogram_stats(hist: np.ndarray, num_frames: int) -> dict[str, np.ndarray]:
    """Per-channel stats in [0, 1], shape (3, 1, 1), of a (3, 256) uint8 histogram."""
    levels = np.arange(256, dtype=np.float64)
    total = hist.sum(axis=1).astype(np.float64)
    mean = (hist * levels).sum(axis=1) / total
    var = np.maximum((hist * levels**2).sum(axis=1) / total - mean**2, 0.0)
    present = hist > 0
    cdf = np.cumsum(hist, axis=1)
    stats = {
        "min": np.argmax(present, axis=1).astype(np.float64),
        "max": 255.0 - np.argmax(present[:, ::-1], axis=1),
        "mean": mean,
        "std": np.sqrt(var),
    }
    for q, key in zip(QUANTILES, QUANTILE_KEYS, strict=True):
        stats[key] = np.array([np.searchsorted(cdf[c], q * total[c]) for c in range(3)], dtype=np.float64)
    out = {key: (value / 255.0).reshape(3, 1, 1) for key, value in stats.items()}
    out["count"] = np.array([num_frames], dtype=np.int64)
    return out


def aggregate(stats_list: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """lerobot's aggregate_feature_stats: combine per-episode stats of one feature."""
    means = np.stack([s["mean"] for s in stats_list])
    variances = np.stack([s["std"] ** 2 for s in stats_list])
    counts = np.stack([s["count"] for s in stats_list]).astype(np.float64)
    total = counts.sum(axis=0)
    while counts.ndim < means.ndim:
        counts = np.expand_dims(counts, axis=-1)
    mean = (means * counts).sum(axis=0) / total
    variance = ((variances + (means - mean) ** 2) * counts).sum(axis=0) / total
    out = {
        "min": np.min(np.stack([s["min"] for s in stats_list]), axis=0),
        "max": np.max(np.stack([s["max"] for s in stats_list]), axis=0),
        "mean": mean,
        "std": np.sqrt(variance),
        "count": total.astype(np.int64),
    }
    for key in QUANTILE_KEYS:
        out[key] = (np.stack([s[key] for s in stats_list]) * counts).sum(axis=0) / total
    return out


def stats_lists(stats: dict[str, np.ndarray]) -> dict[str, Any]:
    return {key: value.tolist() for key, value in stats.items()}
