"""The built-in inpainter's source selection, before and after, side by side on real frames.

Issue 20's completion protocol (``benchmarks/real_visual.py``): a window of real frames per
clip, synthetic arm masks pasted on smooth paths, the fill compared with the real pixels
inside the mask (without the real person's pixels). Here two settings run in one process on
the same frames and masks, alternately and ``--repeats`` times each, so their times are a
ratio on the same machine:

- ``before``: 16 sources spaced geometrically over ±90 frames, OpenCV's 2000 RANSAC
  iterations, no context-error check, the flow carried into the region at full resolution;
- ``after``: ``params.yaml`` as shipped (every one of the 16 nearest frames, then 32 spread
  out; 300 RANSAC iterations; sources whose band disagrees by more than 14 grey levels
  dropped; the coarse scales of the flow fill on a coarse grid).

Every ``--step``-th frame of the window is filled (the others are sources only). Prints one
line per (setting, clip, repeat) and the last line

    inpaint_sources psnr_before=<x> psnr_after=<y> time_ratio=<after / before>

(PSNR: median over the filled frames of all clips; time: summed over clips, median over
repeats).

    python benchmarks/inpaint_sources.py [--videos A.mp4 B.mp4] [--step 3] [--repeats 2]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from ego2robot import config
from ego2robot.evaluation import completion as protocol
from ego2robot.evaluation.image_metrics import psnr
from ego2robot.evaluation.workspace import REAL_CLIPS
from ego2robot.visual.removal import registration
from ego2robot.visual.removal.fill import inpaint_video
from ego2robot.visual.removal.regions import person_free
from ego2robot.visual.removal.settings import BuiltinInpainterSettings

PARAMS = config.load_params()

BEFORE = {"max_sources": 16, "near_sources": 0, "ransac_max_iters": 2000, "max_context_error": 0.0}
BEFORE_GRID_SIGMA_PX = float("inf")  # every flow-fill scale blurred at full resolution


def fill_psnrs(frames: np.ndarray, masks: np.ndarray, person: np.ndarray, settings: dict, step: int) -> list[float]:
    """PSNR inside the pasted mask (without the real person) of every ``step``-th frame."""
    sources = person_free(frames, masks, BuiltinInpainterSettings.from_params(settings).unmasked_source_max_person)
    targets = range(0, len(frames), step)
    filled = inpaint_video(frames, masks, settings, targets=targets, sources=sources).frames
    out = []
    for t in targets:
        compared = masks[t] & ~person[t]
        if compared.sum() >= protocol.MIN_COMPARED_PX:
            out.append(psnr(filled[t], frames[t], compared))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--videos", nargs="+", type=Path, default=REAL_CLIPS)
    parser.add_argument("--window", type=int, default=120)
    parser.add_argument("--step", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    clips = [v for v in args.videos if v.exists()]
    if not clips:
        sys.exit(f"no clip found among {[str(v) for v in args.videos]}")
    shipped = dict((PARAMS["inpaint"].get("settings") or {}).get("builtin") or {})
    settings = {
        "before": ({**shipped, **BEFORE}, BEFORE_GRID_SIGMA_PX),
        "after": (shipped, registration.FLOW_FILL_GRID_SIGMA_PX),
    }
    shapes = protocol.arm_shapes("right-000", PARAMS)
    windows = []
    for index, clip in enumerate(clips):
        frames = protocol.window(clip, args.window, PARAMS)
        height, width = frames.shape[1:3]
        masks = protocol.pasted_masks(shapes, (width, height), len(frames), args.seed + index, 0.2)
        person = protocol.person_masks(frames)
        windows.append((clip, frames, masks, person))
    psnrs: dict[str, list[float]] = {name: [] for name in settings}
    times: dict[str, list[float]] = {name: [] for name in settings}
    for repeat in range(args.repeats):
        for name, (values, grid) in settings.items():
            registration.FLOW_FILL_GRID_SIGMA_PX = grid
            total = 0.0
            for clip, frames, masks, person in windows:
                start = time.perf_counter()
                values_db = fill_psnrs(frames, masks, person, values, args.step)
                seconds = time.perf_counter() - start
                total += seconds
                if repeat == 0:
                    psnrs[name].extend(values_db)
                print(
                    f"{name:<7} {clip.stem:<22} repeat {repeat}  psnr_median={np.median(values_db):.2f}  {seconds:.1f} s",
                    flush=True,
                )
            times[name].append(total)
    registration.FLOW_FILL_GRID_SIGMA_PX = settings["after"][1]
    ratio = float(np.median(times["after"]) / np.median(times["before"]))
    print(
        f"inpaint_sources psnr_before={np.median(psnrs['before']):.2f} psnr_after={np.median(psnrs['after']):.2f} time_ratio={ratio:.2f}"
    )


if __name__ == "__main__":
    main()
