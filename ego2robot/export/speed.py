"""Per-source speed alignment at export (§3.1, App. A.3): which curated frames go out, at what rate.

``speed_factor`` f is the source's fraction of its frame rate (ANT and EgoDex 0.60, EgoVerse
0.45, ViTRA 0.25). Two modes (``export.speed_mode``):

- ``subsample`` (as shipped): keep a fraction f of the curated frames, evenly in time, and
  declare the dataset at ``fps · f``. Over the V curated frames of an episode, the j-th
  curated frame (j = 0, 1, …) is kept when ⌈(j + 1) f⌉ > ⌈j f⌉, which keeps the first one and
  ⌈V f⌉ in all, so the exported count is the curated count times f within one frame per
  episode. Timestamps stay real time (frame k at k / (fps · f)); each step of the exported
  sequence spans 1 / f source frames, so a policy stepping at the dataset's rate sees the
  human motion at the robot's pace of one step per 1 / f human frames.
- ``retime``: keep every curated frame and declare the dataset at ``fps · f``: the same
  frames played 1 / f times slower (the motion per second scaled by f).
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from ego2robot.action.gaps import runs
from ego2robot.errors import ConfigError

MODES = ("subsample", "retime")


def export_fps(fps: float, factor: float) -> float:
    """The exported frame rate ``fps · factor``, as an exact-enough float (15 · 0.6 = 9)."""
    return float(Fraction(fps).limit_denominator(1001) * Fraction(factor).limit_denominator(1000))


def select_frames(curated: np.ndarray, factor: float, mode: str) -> np.ndarray:
    """Indices of the source frames exported from one episode's (T,) curated mask."""
    if mode not in MODES:
        raise ConfigError("export.speed_mode", f"{mode!r} is not one of {MODES}")
    if not 0.0 < factor <= 1.0:
        raise ConfigError("sources.<name>.speed_factor", f"{factor} is not in (0, 1]")
    frames = np.flatnonzero(np.asarray(curated, bool))
    if mode == "retime":
        return frames
    j = np.arange(len(frames))
    keep = np.ceil((j + 1) * factor - 1e-9) > np.ceil(j * factor - 1e-9)
    return frames[keep]


def split_at_gaps(selected: np.ndarray, curated: np.ndarray, max_join_gap: int = 0) -> list[np.ndarray]:
    """``selected`` grouped by the stretch of curated frames each index lies in: one exported
    episode per stretch. Two runs of curated frames separated by at most ``max_join_gap``
    removed frames are one stretch (``export.max_join_gap_s``): the exported step across the
    gap goes from the last frame before it to the first after it, the straight-line motion
    over the frames curation removed. With 0 no step jumps across removed frames."""
    if max_join_gap < 0:
        raise ConfigError("export.max_join_gap_s", f"must be >= 0, got {max_join_gap} frames")
    run_of = np.full(len(curated), -1)
    stretch, last_end = -1, None
    for start, end in runs(curated):
        if last_end is None or start - last_end > max_join_gap:
            stretch += 1
        run_of[start:end] = stretch
        last_end = end
    groups = run_of[selected]
    return [selected[groups == g] for g in np.unique(groups) if g >= 0]


def floor_frames(min_episode_s: float, fps_out: float) -> int:
    """The fewest exported frames an episode may have: ``min_episode_s`` at the exported rate
    (``export.min_episode_s``), at least 1."""
    if min_episode_s < 0:
        raise ConfigError("export.min_episode_s", f"must be >= 0, got {min_episode_s}")
    return max(1, int(np.ceil(min_episode_s * fps_out - 1e-9)))
