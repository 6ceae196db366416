"""Path B's adjacent-episode sources (``inpaint.adjacent_episodes``) on real frames: the fill
of each episode with and without the frames of the episodes cut next to it.

The windows and pasted masks of ``benchmarks/real_visual.py``'s completion (``--window``
frames from the middle of each clip at the working size, synthetic arm masks on a smooth
random path, the pixels the person segmenter calls person left out of the comparison). The
window is cut into episodes of ``--episode-frames`` as Path B cuts a video, and every
episode is filled twice, side by side in this process, by the built-in with ``params.yaml``'s
``inpaint.settings.builtin``:

- **alone**: the episode's own frames, as with ``adjacent_episodes: false``;
- **adjacent**: the episode's frames extended on each side by up to the fill's reach
  (``max_offset_frames``) of the neighbouring episodes' frames, sources only, as
  :func:`ego2robot.visual.removal.stage.run_inpaint` extends them.

Per clip: the PSNR in the pasted mask pooled over the episodes' frames (against the real
pixels), the share of the mask no frame saw (filled spatially) and the fill's time; last
line (pooled over the clips)

    adjacent_episodes psnr_alone=<x> psnr_adjacent=<y> unseen_alone=<a> unseen_adjacent=<b> time_ratio=<adjacent / alone>

    python benchmarks/adjacent_episodes.py [--videos A.mp4 B.mp4] [--window 180] [--episode-frames 45]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ego2robot import config
from ego2robot.evaluation import completion as protocol
from ego2robot.evaluation.image_metrics import pooled_psnr
from ego2robot.evaluation.workspace import REAL_CLIPS
from ego2robot.sources.common import safe_id
from ego2robot.visual.removal.fill import inpaint_video
from ego2robot.visual.removal.settings import inpaint_context_frames

PARAMS = config.load_params()


def fill_episodes(
    frames: np.ndarray,
    masks: np.ndarray,
    person: np.ndarray,
    cuts: list[tuple[int, int]],
    settings: dict,
    reach: int,
    adjacent: bool,
) -> tuple[list[np.ndarray], int, int, float]:
    """(squared errors on the compared pixels, unseen pixels, mask pixels, seconds) of filling
    every cut, alone or with up to ``reach`` frames of the neighbouring cuts as sources."""
    errors: list[np.ndarray] = []
    unseen, masked, seconds = 0, 0, 0.0
    for a, b in cuts:
        lo, hi = (max(0, a - reach), min(len(frames), b + reach)) if adjacent else (a, b)
        start = time.perf_counter()
        result = inpaint_video(frames[lo:hi], masks[lo:hi], settings, targets=range(a - lo, b - lo))
        seconds += time.perf_counter() - start
        for t in range(a, b):
            compared = masks[t] & ~person[t]
            errors.append(((result.frames[t - lo].astype(float) - frames[t].astype(float))[compared] ** 2).ravel())
            unseen += int((result.unseen[t - lo] & masks[t]).sum())
            masked += int(masks[t].sum())
    return errors, unseen, masked, seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--videos", nargs="+", type=Path, default=REAL_CLIPS)
    parser.add_argument("--window", type=int, default=180)
    parser.add_argument("--episode-frames", type=int, default=45)
    parser.add_argument("--shapes-episode", default="right-000")
    parser.add_argument("--path-amplitude", type=float, default=0.2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    params = PARAMS["inpaint"]
    settings = (params.get("settings") or {}).get("builtin")
    reach = inpaint_context_frames(params)
    shapes = protocol.arm_shapes(args.shapes_episode, PARAMS)
    totals: dict[bool, list] = {False: [[], 0, 0, 0.0], True: [[], 0, 0, 0.0]}
    print(f"{'clip':<22} {'episodes':>8} {'alone dB':>8} {'adj dB':>7} {'unseen':>7} {'adj':>6} {'s':>6} {'adj s':>6}")
    for index, clip in enumerate(args.videos):
        frames = protocol.window(clip, args.window, PARAMS)
        height, width = frames.shape[1:3]
        masks = protocol.pasted_masks(shapes, (width, height), len(frames), args.seed + index, args.path_amplitude)
        person = protocol.person_masks(frames)
        cuts = [(a, min(a + args.episode_frames, len(frames))) for a in range(0, len(frames), args.episode_frames)]
        rows = {}
        for adjacent in (False, True):
            rows[adjacent] = fill_episodes(frames, masks, person, cuts, settings, reach, adjacent)
            totals[adjacent] = [total + row for total, row in zip(totals[adjacent], rows[adjacent])]
        alone, adj = rows[False], rows[True]
        print(
            f"{safe_id(clip.stem):<22} {len(cuts):>8} {pooled_psnr(alone[0]):>8.2f}"
            f" {pooled_psnr(adj[0]):>7.2f} {alone[1] / alone[2]:>7.3f} {adj[1] / adj[2]:>6.3f}"
            f" {alone[3]:>6.0f} {adj[3]:>6.0f}",
            flush=True,
        )
    alone, adj = totals[False], totals[True]
    print(
        f"adjacent_episodes psnr_alone={pooled_psnr(alone[0]):.2f} psnr_adjacent={pooled_psnr(adj[0]):.2f}"
        f" unseen_alone={alone[1] / alone[2]:.3f} unseen_adjacent={adj[1] / adj[2]:.3f}"
        f" time_ratio={adj[3] / max(alone[3], 1e-9):.2f}"
    )


if __name__ == "__main__":
    main()
