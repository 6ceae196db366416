"""Registration of a source frame onto a target for the fill (step 2–3 of :mod:`ego2robot.visual.removal.fill`).

The homography comes from :class:`~ego2robot.visual.homography.FrameTracker` with the
fill's settings (:func:`tracker_settings`); the source is warped into the target's crop only
(:func:`warp_source`), then refined where the homography leaves parallax (DIS optical flow
carried into the region, :func:`fill_flow`) and the exposure differs (a per-channel gain):
:func:`refine_source`. :func:`context_error` judges the result on the band around the region.
"""

from __future__ import annotations

import cv2
import numpy as np

from ego2robot.visual.homography import TrackerSettings
from ego2robot.visual.removal.settings import BuiltinInpainterSettings

FLOW_MIN_PX = 0.5  # flow refinement is skipped where the median flow around the region is below this (registered)


def tracker_settings(s: BuiltinInpainterSettings) -> TrackerSettings:
    """The registration of step 2: corners away from the source's fill region, tracks
    not ending in the target's, and a homography only where ``min_inliers`` tracks agree."""
    return TrackerSettings(
        max_corners=s.max_corners,
        exclude_margin_px=s.corner_margin_px,
        ransac_px=s.ransac_px,
        ransac_max_iters=s.ransac_max_iters,
        min_tracks=s.min_inliers,
        min_inliers=s.min_inliers,
        drop_excluded_landings=True,
    )


def crop_box(ys: np.ndarray, xs: np.ndarray, margin: int, height: int, width: int) -> tuple[int, int, int, int]:
    """[y0, y1) × [x0, x1): the region's bounding box grown by ``margin``, inside the image."""
    return (
        max(int(ys.min()) - margin, 0),
        min(int(ys.max()) + margin + 1, height),
        max(int(xs.min()) - margin, 0),
        min(int(xs.max()) + margin + 1, width),
    )


def crop_homography(H: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    """``H`` composed with the translation into the target's crop ``box`` = (y0, y1, x0, x1)."""
    return np.array([[1.0, 0.0, -box[2]], [0.0, 1.0, -box[0]], [0.0, 0.0, 1.0]]) @ H


def warp_free(free: np.ndarray, H: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    """(h, w) uint8: a source's person-free pixels ``free`` warped by ``H`` into the crop ``box``."""
    y0, y1, x0, x1 = box
    return cv2.warpPerspective(
        free.astype(np.uint8), crop_homography(H, box), (x1 - x0, y1 - y0), flags=cv2.INTER_NEAREST
    )


def warp_source(
    frame: np.ndarray, free: np.ndarray, H: np.ndarray, box: tuple[int, int, int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """The source frame and its person-free pixels warped by ``H`` into the target's crop
    ``box`` only (the homography composed with the crop's translation)."""
    y0, y1, x0, x1 = box
    warped = cv2.warpPerspective(frame, crop_homography(H, box), (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR)
    return warped, warp_free(free, H, box)


def context_ring(region: np.ndarray, context_px: int) -> np.ndarray:
    """``region`` (h, w) bool grown by ``context_px`` with a square element: the region and
    the band around it that the refinement, the gain and the context error read."""
    return cv2.dilate(region.astype(np.uint8), np.ones((2 * context_px + 1,) * 2, np.uint8)) > 0


def context_error(target: np.ndarray, warped: np.ndarray, band: np.ndarray) -> float:
    """Mean absolute difference (grey levels, over the RGB channels) between the target
    crop and a warped source on ``band``, the known pixels around the fill region; 0 where
    fewer than 16 are known (nothing to judge by)."""
    if int(band.sum()) < 16:
        return 0.0
    return float(np.mean(cv2.mean(cv2.absdiff(target, warped), band.astype(np.uint8))[:3]))


def refine_source(
    target: np.ndarray,
    region: np.ndarray,
    warped: np.ndarray,
    seen: np.ndarray,
    s: BuiltinInpainterSettings,
    dis=None,
    near: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """A homography-warped source crop made to fit the target crop better.

    - **Flow**: the homography is exact only for a rotating camera or a plane; the rest is
      parallax. DIS optical flow from the target to the warped source is measured where
      both are known (outside the region, seen in the source) and carried into the region
      by :func:`fill_flow` (parallax varies smoothly across a surface), then the source is
      resampled along it: w'(x) = w(x + f(x)).
    - **Gain**: the exposure and the speculars of steel and glass change with the view; a
      per-channel gain, the ratio of the target's to the source's mean over the ring of
      known pixels around the region (clipped to [0.67, 1.5]), matches them.

    ``near``: the region grown by ``context_px`` (the gain's ring), computed when not given.
    """
    if near is None:
        near = context_ring(region, s.context_px)
    known = (seen > 0) & ~region
    if known.sum() < 16:
        return warped, seen
    if s.flow_refine and dis is not None:
        flow = dis.calc(cv2.cvtColor(target, cv2.COLOR_RGB2GRAY), cv2.cvtColor(warped, cv2.COLOR_RGB2GRAY), None)
        if np.median(np.linalg.norm(flow[known], axis=1)) < FLOW_MIN_PX:
            return _gain(target, warped, known & near, s), seen  # registered already: flow would add noise
        flow = fill_flow(flow, known)
        h, w = region.shape
        mx = flow[..., 0] + np.arange(w, dtype=np.float32)[None, :]
        my = flow[..., 1] + np.arange(h, dtype=np.float32)[:, None]
        warped = cv2.remap(warped, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        seen = cv2.remap(seen, mx, my, cv2.INTER_NEAREST, borderValue=0)
        known = (seen > 0) & ~region
        if known.sum() < 16:
            return warped, seen
    return _gain(target, warped, known & near, s), seen


FLOW_FILL_SIGMAS_PX = (3.0, 9.0, 27.0, 81.0)  # normalised-convolution scales, finest first
FLOW_FILL_GRID_SIGMA_PX = 3.0  # a scale σ is blurred on a grid σ / this times coarser (the blur is then 3 px there)


def fill_flow(flow: np.ndarray, known: np.ndarray) -> np.ndarray:
    """(h, w, 2) flow with the unknown pixels interpolated from the known ones by
    normalised convolution, f(x) = (G_σ * (k f))(x) / (G_σ * k)(x), at the finest σ of
    :data:`FLOW_FILL_SIGMAS_PX` whose support reaches x (k = 1 where known). Much cheaper
    than an inpainting of each component and as smooth; pixels no scale reaches take the
    median known flow.

    The coarse scales are computed on a grid coarsened by σ / :data:`FLOW_FILL_GRID_SIGMA_PX`
    (area averages of k f and k, blurred there, bilinearly brought back): a Gaussian of σ
    passes nothing finer than its grid would hold, and a full-resolution blur of σ = 81 px
    cost most of the refinement's time."""
    out = flow.copy()
    weight = known.astype(np.float32)
    done = known.copy()
    weighted = flow * weight[..., None]
    for sigma in FLOW_FILL_SIGMAS_PX:
        den = _blurred(weight, sigma)
        take = ~done & (den > 1e-3)
        if take.any():
            num = _blurred(weighted, sigma)
            out[take] = num[take] / den[take][:, None]
            done |= take
        if done.all():
            return out
    out[~done] = np.median(flow[known], axis=0)
    return out


def _blurred(image: np.ndarray, sigma: float) -> np.ndarray:
    """``image`` convolved with G_σ, on a grid coarsened by σ / FLOW_FILL_GRID_SIGMA_PX when
    that is at least 2 (see :func:`fill_flow`)."""
    factor = int(sigma // FLOW_FILL_GRID_SIGMA_PX)
    if factor < 2:
        return cv2.GaussianBlur(image, (0, 0), sigma)
    size = (image.shape[1], image.shape[0])
    coarse = (max(1, -(-size[0] // factor)), max(1, -(-size[1] // factor)))
    small = cv2.resize(image, coarse, interpolation=cv2.INTER_AREA)
    small = cv2.GaussianBlur(small, (0, 0), sigma / factor)
    return cv2.resize(small, size, interpolation=cv2.INTER_LINEAR)


def _gain(target: np.ndarray, warped: np.ndarray, ring: np.ndarray, s: BuiltinInpainterSettings) -> np.ndarray:
    """``warped`` times the per-channel gain of :func:`refine_source` (unchanged when the
    gain is off or within 2 % of 1, where rounding would only add noise)."""
    if not s.gain_compensation or ring.sum() < 16:
        return warped
    ring_u8 = ring.astype(np.uint8)  # cv2.mean over a mask: a tenth of the time of boolean indexing
    gain = (np.array(cv2.mean(target, ring_u8)[:3]) + 1.0) / (np.array(cv2.mean(warped, ring_u8)[:3]) + 1.0)
    if np.abs(gain - 1.0).max() < 0.02:
        return warped
    return np.clip(warped * np.clip(gain, 0.67, 1.5), 0, 255).astype(np.uint8)
