"""The fill of pixels no frame saw, on real frames: Telea (the shipped setting), PatchMatch, and
PatchMatch carried with the camera, side by side.

On egocentric footage the arm stays in the lower part of the view, so much of what it hides
is seen by no frame and must be filled spatially. Here the background is known: per clip
(default both videos in ``../shared/data/``) a window of ``--window`` frames from the middle
at the working size (as ``real_visual.py``'s completion), and one synthetic arm mask
(``--shapes-episode``'s middle frame, fitted bottom-centred as there) pasted at the same
place in every frame: an arm held still in the view, whose background only the camera's own
motion uncovers. Every frame is filled with ``params.yaml``'s ``inpaint.settings.builtin``
and ``spatial_method`` / ``spatial_carry`` set per variant, in one process, alternately,
and measured on the pixels no frame saw (``unseen``) minus those the person segmenter calls
person in the real frame:

- ``psnr``: against the real pixels (pooled over the window);
- ``texture``: the fill's local contrast over the real pixels' (mean absolute Laplacian of
  the grey image on those pixels): 1 = as much texture as the scene, near 0 = a smooth smear;
- ``flicker``: the mean |Δ| of those pixels from one frame to the next after warping the
  earlier frame by their homography (the fill's own registration), against the same
  measure on the real frames (``real``): what a fill adds on top of the scene's own change;
- ``s``: process time of the fill.

Last line (medians over clips):

    spatial_fill telea_psnr=<x> patchmatch_psnr=<y> carried_psnr=<z> telea_texture=... carried_flicker=... time_ratio=<carried / telea>

    python benchmarks/spatial_fill.py [--videos A.mp4 B.mp4] [--window 40]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np

from ego2robot import config
from ego2robot.evaluation import completion as protocol
from ego2robot.evaluation.image_metrics import pooled_psnr
from ego2robot.evaluation.workspace import REAL_CLIPS
from ego2robot.visual.homography import FrameTracker
from ego2robot.visual.removal.fill import inpaint_video
from ego2robot.visual.removal.regions import fill_regions
from ego2robot.visual.removal.registration import tracker_settings
from ego2robot.visual.removal.settings import BuiltinInpainterSettings

PARAMS = config.load_params()

VARIANTS = {
    "telea": {"spatial_method": "telea", "spatial_carry": False},
    "patchmatch": {"spatial_method": "patchmatch", "spatial_carry": False},
    "carried": {"spatial_method": "patchmatch", "spatial_carry": True},
}


def held_still_masks(shape_episode: str, size: tuple[int, int], length: int) -> np.ndarray:
    """(length, H, W) bool: the episode's middle arm mask, fitted to ``size`` = (W, H), in every frame."""
    shapes = protocol.arm_shapes(shape_episode, PARAMS)
    fitted = protocol.fitted_shape(shapes[len(shapes) // 2], size) > 0
    return np.repeat(fitted[None], length, axis=0)


def texture(image: np.ndarray, where: np.ndarray) -> float:
    """Mean absolute Laplacian of the grey image on ``where``."""
    grey = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float32)
    return float(np.abs(cv2.Laplacian(grey, cv2.CV_32F, ksize=3))[where].mean())


def flicker(frames: np.ndarray, where: np.ndarray, steps: list[np.ndarray | None]) -> float:
    """Median over consecutive pairs of the mean |frames[t + 1] − H_t frames[t]| on the
    pixels of ``where`` in both (H_t: the homography t → t + 1, None where not registered)."""
    height, width = where.shape[1:]
    values = []
    for t, H in enumerate(steps):
        if H is None:
            continue
        warped = cv2.warpPerspective(frames[t], H, (width, height))
        both = where[t + 1] & (cv2.warpPerspective(where[t].astype(np.uint8), H, (width, height)) > 0)
        if both.sum() >= protocol.MIN_COMPARED_PX:
            values.append(float(np.abs(warped[both].astype(int) - frames[t + 1][both].astype(int)).mean()))
    return float(np.median(values)) if values else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--videos", nargs="+", type=Path, default=REAL_CLIPS)
    parser.add_argument("--window", type=int, default=40)
    parser.add_argument("--shapes-episode", default="right-000")
    args = parser.parse_args()
    shipped = (PARAMS["inpaint"].get("settings") or {}).get("builtin") or {}
    results: dict[str, dict[str, list[float]]] = {
        v: {"psnr": [], "texture": [], "flicker": [], "s": []} for v in VARIANTS
    }
    for clip in args.videos:
        frames = protocol.window(clip, args.window, PARAMS)
        height, width = frames.shape[1:3]
        masks = held_still_masks(args.shapes_episode, (width, height), len(frames))
        person = protocol.person_masks(frames)
        s = BuiltinInpainterSettings.from_params(shipped)
        regions = fill_regions(masks, s.mask_dilation_px)
        grey = np.stack([cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in frames])
        tracker = FrameTracker(grey, regions, tracker_settings(s))
        steps = [tracker.homography(t, t + 1) for t in range(len(frames) - 1)]
        filled = {}
        for name, extra in VARIANTS.items():
            start = time.process_time()
            filled[name] = inpaint_video(frames, masks, {**shipped, **extra})
            results[name]["s"].append(time.process_time() - start)
        unseen = filled["telea"].unseen & masks & ~person  # the same for every variant: the sources do not change
        real = flicker(frames, unseen, steps)
        real_texture = np.mean([texture(frames[t], unseen[t]) for t in range(len(frames)) if unseen[t].any()])
        print(
            f"# {clip.stem}: {len(frames)} frames {width}x{height}, unseen {unseen.sum() / max(masks.sum(), 1):.3f} of the mask,"
            f" real flicker {real:.2f}, real texture {real_texture:.2f}"
        )
        for name, result in filled.items():
            where = unseen.any(axis=(1, 2))
            squared = [
                ((result.frames[t].astype(float) - frames[t].astype(float)) ** 2)[unseen[t]].ravel()
                for t in np.flatnonzero(where)
            ]
            value = {
                "psnr": pooled_psnr(squared),
                "texture": float(
                    np.mean([texture(result.frames[t], unseen[t]) for t in np.flatnonzero(where)]) / real_texture
                ),
                "flicker": flicker(result.frames, unseen, steps) - real,
            }
            for key, v in value.items():
                results[name][key].append(v)
            print(
                f"{clip.stem:<22} {name:<11} psnr={value['psnr']:.2f} texture={value['texture']:.2f}"
                f" flicker={value['flicker']:+.2f} s={results[name]['s'][-1]:.1f}",
                flush=True,
            )
    med = {name: {k: float(np.median(v)) for k, v in r.items()} for name, r in results.items()}
    print(
        "spatial_fill "
        + " ".join(f"{n}_psnr={med[n]['psnr']:.2f}" for n in VARIANTS)
        + " "
        + " ".join(f"{n}_texture={med[n]['texture']:.2f}" for n in VARIANTS)
        + " "
        + " ".join(f"{n}_flicker={med[n]['flicker']:+.2f}" for n in VARIANTS)
        + f" time_ratio={med['carried']['s'] / med['telea']['s']:.2f}"
    )


if __name__ == "__main__":
    main()
