"""What the real-video completion PSNR is made of: how far in time the fill had to reach, and
how well one source frame that far away can match at all.

The same windows and pasted masks as ``benchmarks/real_visual.py``'s completion (120 frames
from the middle of each clip at the working size, synthetic arm masks on a smooth random
path, the pixels the person segmenter calls person left out), every ``--step``-th frame:

1. **The shipped fill, by source distance.** :func:`ego2robot.visual.removal.fill.inpaint_video`
   with ``params.yaml``'s ``inpaint.settings.builtin`` and ``trace=True``: each fill pixel's
   nearest source offset |s − t|. Per class (2–5, 6–15, 16–40, > 40 frames, never seen =
   filled spatially) its share of the compared pixels and the PSNR pooled over them.
2. **One source at a fixed distance.** For offsets k in ``--offsets``, frame t + k (t − k
   at the window's end) registered to t exactly as the fill registers a source (homography
   fitted to tracks outside both regions, then the DIS flow and gain refinement), and its
   PSNR (median over frames) on the ring around the region, where the flow was measured,
   and inside the pasted mask, where the real pixels are the reference. This bounds what
   copying from that far can reach on the clip: codec noise, motion blur, moving speculars
   and parallax between the two frames.

One line per clip and class / offset, then per clip

    completion_sources <clip> fill_psnr=<x> single_source_in_mask off<k>=<x> ...

    python benchmarks/completion_sources.py [--videos A.mp4 B.mp4] [--step 4] [--offsets 2 5 10 20]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np

from ego2robot import config
from ego2robot.evaluation import completion as protocol
from ego2robot.evaluation.image_metrics import pooled_psnr, psnr
from ego2robot.evaluation.workspace import REAL_CLIPS
from ego2robot.visual.homography import FrameTracker
from ego2robot.visual.removal.fill import inpaint_video
from ego2robot.visual.removal.regions import fill_regions
from ego2robot.visual.removal.registration import context_ring, crop_box, refine_source, tracker_settings, warp_source
from ego2robot.visual.removal.settings import BuiltinInpainterSettings

CLASSES = ((2, 5), (6, 15), (16, 40), (41, 10_000))
PARAMS = config.load_params()


def psnr_on(a: np.ndarray, b: np.ndarray, where: np.ndarray) -> float:
    """PSNR on ``where``, ``nan`` with fewer than ``MIN_COMPARED_PX`` pixels."""
    if where.sum() < protocol.MIN_COMPARED_PX:
        return float("nan")
    return psnr(a, b, where)


def fill_by_offset(
    frames: np.ndarray, masks: np.ndarray, person: np.ndarray, targets: list[int], settings: dict
) -> dict[str, tuple[float, float]]:
    """Class → (share of compared pixels, pooled PSNR) of the shipped fill."""
    result = inpaint_video(frames, masks, settings, targets=range(len(frames)), trace=True)
    errors: dict[str, list[np.ndarray]] = {}
    for t in targets:
        compared = masks[t] & ~person[t]
        squared = ((result.frames[t].astype(float) - frames[t].astype(float)) ** 2).mean(axis=2)
        offset = result.source_offset[t]
        classes = {"never seen": compared & result.unseen[t]}
        for lo, hi in CLASSES:
            classes[f"{lo}-{hi}" if hi < 10_000 else f">{lo - 1}"] = (
                compared & ~result.unseen[t] & (offset >= lo) & (offset <= hi)
            )
        classes["all"] = compared
        for name, where in classes.items():
            errors.setdefault(name, []).append(squared[where])
    total = sum(e.size for e in errors["all"])
    return {name: (sum(e.size for e in errs) / max(total, 1), pooled_psnr(errs)) for name, errs in errors.items()}


def single_source(
    frames: np.ndarray, masks: np.ndarray, targets: list[int], offsets: list[int], settings: dict
) -> dict[int, tuple[float, float]]:
    """Offset → (median ring PSNR, median in-mask PSNR) of one source that far, registered
    as the fill registers it."""
    s = BuiltinInpainterSettings.from_params(settings)
    regions, occluded = fill_regions(masks, s.mask_dilation_px), fill_regions(masks, s.source_margin_px)
    gray = np.stack([cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in frames])
    tracker = FrameTracker(gray, regions, tracker_settings(s))
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_FAST)
    height, width = masks.shape[1:]
    out: dict[int, tuple[list[float], list[float]]] = {k: ([], []) for k in offsets}
    for t in targets:
        ys, xs = np.nonzero(regions[t])
        box = crop_box(ys, xs, s.context_px, height, width)
        region = regions[t][box[0] : box[1], box[2] : box[3]]
        pasted = masks[t][box[0] : box[1], box[2] : box[3]]
        target = frames[t][box[0] : box[1], box[2] : box[3]]
        ring = context_ring(region, s.context_px)
        for k in offsets:
            source = t + k if t + k < len(frames) else t - k
            if not 0 <= source < len(frames):
                continue
            H = tracker.fit(source, t, tracker.chained(source, t))
            if H is None:
                continue
            warped, seen = warp_source(frames[source], ~occluded[source], H, box)
            warped, seen = refine_source(target, region, warped, seen, s, dis, ring)
            out[k][0].append(psnr_on(warped, target, (seen > 0) & ring & ~region))
            out[k][1].append(psnr_on(warped, target, (seen > 0) & pasted))
    return {
        k: (float(np.nanmedian(a)) if a else float("nan"), float(np.nanmedian(b)) if b else float("nan"))
        for k, (a, b) in out.items()
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--videos", nargs="+", type=Path, default=REAL_CLIPS)
    parser.add_argument("--window", type=int, default=120)
    parser.add_argument("--step", type=int, default=4, help="every step-th frame of the window is a target")
    parser.add_argument("--offsets", nargs="+", type=int, default=[2, 5, 10, 20])
    parser.add_argument("--shapes-episode", default="right-000")
    parser.add_argument("--path-amplitude", type=float, default=0.2)
    parser.add_argument("--seed", type=int, default=0, help="as real_visual.py: clip i's path is seeded seed + i")
    args = parser.parse_args()
    settings = (PARAMS["inpaint"].get("settings") or {}).get("builtin") or {}
    shapes = protocol.arm_shapes(args.shapes_episode, PARAMS)
    for index, clip in enumerate(args.videos):
        start = time.perf_counter()
        frames = protocol.window(clip, args.window, PARAMS)
        height, width = frames.shape[1:3]
        masks = protocol.pasted_masks(shapes, (width, height), len(frames), args.seed + index, args.path_amplitude)
        person = protocol.person_masks(frames)
        targets = [t for t in range(0, len(frames), args.step) if masks[t].any()]
        by_offset = fill_by_offset(frames, masks, person, targets, settings)
        singles = single_source(frames, masks, targets, args.offsets, settings)
        name = clip.stem
        for cls, (share, value) in by_offset.items():
            print(f"{name:<22} fill from {cls:<10} share={share:.3f} psnr={value:.2f}")
        for k, (ring, inside) in singles.items():
            print(f"{name:<22} one source {k:>3} frames away: ring psnr={ring:.2f} in mask psnr={inside:.2f}")
        print(f"# {name}: {len(targets)} targets in {time.perf_counter() - start:.0f} s", flush=True)
        print(
            f"completion_sources {name} fill_psnr={by_offset['all'][1]:.2f} single_source_in_mask "
            + " ".join(f"off{k}={inside:.2f}" for k, (_, inside) in singles.items()),
            flush=True,
        )


if __name__ == "__main__":
    main()
