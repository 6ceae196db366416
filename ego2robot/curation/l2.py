"""L2 trajectory statistics (App. A.5), per dataset (one source × one morphology).

All statistics are over the frames still valid after L1; an arm that is not valid in a frame
contributes NaN there and is ignored.

Range filter. Per action dimension d, with Q1_d and Q99_d the 1st and 99th percentiles,
a frame is flagged when any dimension lies outside

    [Q1_d − k (Q99_d − Q1_d),  Q99_d + k (Q99_d − Q1_d)],   k = 3.

Sudden-change filter (the paper gives the signals, not the rule; ours). For a stream x (the
state, with its rotation in a continuous chart, and the action), per episode and dimension:

    residual      r_t = x_t − median(x_{t−h} … x_{t+h})     (window 2h + 1 frames, centred)
    acceleration  a_t = x_t − 2 x_{t−1} + x_{t−2}
    jerk          j_t = x_t − 3 x_{t−1} + 3 x_{t−2} − x_{t−3}

with NaN wherever a frame it needs is invalid, so gaps never produce a spike. The threshold
of each (stream, signal, dimension) is ``factor × quantile_q(|signal|)`` over the whole
dataset, floored at 1 % of that dimension's Q1–Q99 spread (a dimension that is constant
almost everywhere, such as a gripper that rarely moves, would otherwise flag every motion).
A frame is flagged when any signal of any dimension exceeds its threshold. The quantile is
of the dataset's own distribution, so the rule adapts to each source and robot; a factor of
2 over the 99.5th percentile flags only steps far outside what the dataset normally does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter

from ego2robot.settings import section

OUT_OF_RANGE = "action_out_of_range"
SUDDEN_CHANGE = "sudden_change"
SIGNALS = ("residual", "acceleration", "jerk")


@dataclass
class SuddenChangeSettings:
    """``curation.l2.sudden_change`` (the module doc's rule)."""

    enabled: bool
    signals: list[str]  # of SIGNALS
    streams: list[str]  # state, action
    residual_window_frames: int
    threshold_quantile: float
    threshold_factor: float


@section("curation.l2")
@dataclass
class L2Settings:
    """The ``curation.l2`` section of ``params.yaml`` (no defaults: :mod:`ego2robot.settings`)."""

    quantiles: tuple[float, float]  # Q1, Q99
    iqr_factor: float  # k of the range filter
    sudden_change: SuddenChangeSettings
    max_invalid_ratio: float  # episodes above it are discarded


def quantile_bounds(values: np.ndarray, quantiles: tuple[float, float], factor: float) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) per dimension of ``values`` (N, D) with NaN ignored; ±inf for a dimension
    with no finite value (it flags nothing)."""
    values = np.asarray(values, float)
    lo = np.full(values.shape[1], -np.inf)
    hi = np.full(values.shape[1], np.inf)
    for d in range(values.shape[1]):
        column = values[np.isfinite(values[:, d]), d]
        if column.size:
            q1, q99 = np.quantile(column, quantiles)
            lo[d], hi[d] = q1 - factor * (q99 - q1), q99 + factor * (q99 - q1)
    return lo, hi


def out_of_range(values: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(T,) frames with any finite dimension outside [lo, hi]."""
    values = np.asarray(values, float)
    with np.errstate(invalid="ignore"):
        return ((values < lo) | (values > hi)).any(axis=1)


def change_signal(x: np.ndarray, signal: str, window: int) -> np.ndarray:
    """(T, D) residual, acceleration or jerk of ``x`` (T, D) as the module doc defines them."""
    x = np.asarray(x, float)
    out = np.full_like(x, np.nan)
    if signal == "residual":
        size = max(1, int(window) | 1)  # an odd window, centred
        for d in range(x.shape[1]):
            finite = np.isfinite(x[:, d])
            # A window that reaches an invalid frame gives no residual (NaN).
            # (A centred "full" slice, not mode="same": that one is longer than x when x is
            # shorter than the window.)
            start = (size - 1) // 2
            clean = np.convolve(~finite, np.ones(size), mode="full")[start : start + len(x)] == 0
            median = median_filter(np.where(finite, x[:, d], 0.0), size=size, mode="nearest")
            out[clean, d] = x[clean, d] - median[clean]
        return out
    order = {"acceleration": 2, "jerk": 3}.get(signal)
    if order is None:
        raise ValueError(f"unknown sudden-change signal {signal!r}; expected one of {SIGNALS}")
    if len(x) > order:
        out[order:] = np.diff(x, n=order, axis=0)
    return out


def change_thresholds(signals: list[np.ndarray], spread: np.ndarray, quantile: float, factor: float) -> np.ndarray:
    """(D,) thresholds: ``factor × quantile(|s|)`` over all episodes' finite values, at least
    1 % of ``spread`` (the dimension's Q1–Q99 range); inf where nothing is finite."""
    stacked = np.concatenate([np.abs(s) for s in signals], axis=0) if signals else np.zeros((0, len(spread)))
    out = np.full(stacked.shape[1], np.inf)
    for d in range(stacked.shape[1]):
        column = stacked[np.isfinite(stacked[:, d]), d]
        if column.size:
            out[d] = max(factor * float(np.quantile(column, quantile)), 0.01 * float(spread[d]))
    return out


def exceeds(signal: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """(T,) frames where any finite dimension of ``signal`` exceeds its threshold."""
    with np.errstate(invalid="ignore"):
        return (np.abs(signal) > thresholds).any(axis=1)


def spread(values: np.ndarray, quantiles: tuple[float, float]) -> np.ndarray:
    """(D,) Q99 − Q1 per dimension over finite values (0 where none)."""
    values = np.asarray(values, float)
    out = np.zeros(values.shape[1])
    for d in range(values.shape[1]):
        column = values[np.isfinite(values[:, d]), d]
        if column.size:
            q1, q99 = np.quantile(column, quantiles)
            out[d] = q99 - q1
    return out
