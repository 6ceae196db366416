"""A real clip seen through a moving head: the same pixels with a synthetic camera roll, pan
and zoom, as input for ``real_visual.py --videos`` when no recording with strong head motion
is at hand.

The person and the scene are real; only the camera motion is added. Each frame is warped by
the similarity

    x' = s(t) R(θ(t)) (x - c) + c + d(t)

about the image centre c: roll θ(t) = ``roll_deg`` · sin(2π · 0.35 Hz · t) plus smoothed
noise of a quarter of that amplitude (head jitter), pan d(t) of ``pan_fraction`` of the
frame's size on two slower sines plus smoothed noise, and zoom s(t) = ``zoom`` ± 4 %, which
keeps the reflected border out of most of the frame. A rotation and a zoom about the centre
are what a rotating camera does to the image up to the lens, and a pan is what a small
rotation about the other axes does to the middle of the view; parallax is not added (the
scene is one image), so this tests tracking, masks and the fill under fast image motion, not
under translation. Every draw is seeded (``--seed``).

    python benchmarks/head_motion_clip.py ../shared/data/human_hand_video.mp4 /tmp/desk_moving.mp4
    python benchmarks/real_visual.py --videos /tmp/desk_moving.mp4 --keep /tmp/rv_moving --skip-completion
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from ego2robot.io import video

ROLL_HZ = 0.35  # head roll, about one sway every 3 s
PAN_HZ = (0.23, 0.31)  # sideways and up-down pan
ZOOM_HZ = 0.17
JITTER_FRAMES = 4.0  # smoothing of the noise (Gaussian σ in frames): jitter, not a flicker


def smoothed_noise(rng: np.random.Generator, n: int, amplitude: float, sigma_frames: float) -> np.ndarray:
    """(n,) Gaussian noise smoothed over ``sigma_frames`` and scaled to a standard deviation of
    ``amplitude``."""
    radius = int(3 * sigma_frames)
    kernel = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma_frames) ** 2)
    smooth = np.convolve(rng.standard_normal(n + 2 * radius), kernel / kernel.sum(), mode="valid")
    return amplitude * smooth / max(smooth.std(), 1e-9)


def head_motion(
    n: int, fps: float, width: int, height: int, roll_deg: float, pan_fraction: float, zoom: float, seed: int
) -> np.ndarray:
    """(n, 2, 3) affine maps, frame pixels → moved frame pixels (the module docstring's
    similarity per frame)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fps
    roll = roll_deg * np.sin(2 * np.pi * ROLL_HZ * t) + smoothed_noise(rng, n, roll_deg / 4, JITTER_FRAMES)
    dx = pan_fraction * width * np.sin(2 * np.pi * PAN_HZ[0] * t + 1.0) + smoothed_noise(
        rng, n, pan_fraction * width / 4, JITTER_FRAMES
    )
    dy = pan_fraction * height * np.sin(2 * np.pi * PAN_HZ[1] * t + 2.0) + smoothed_noise(
        rng, n, pan_fraction * height / 4, JITTER_FRAMES
    )
    scale = zoom * (1.0 + 0.04 * np.sin(2 * np.pi * ZOOM_HZ * t))
    maps = np.empty((n, 2, 3))
    for i in range(n):
        maps[i] = cv2.getRotationMatrix2D((width / 2, height / 2), float(roll[i]), float(scale[i]))
        maps[i, :, 2] += (dx[i], dy[i])
    return maps


def moved_frames(path: Path, maps: np.ndarray):
    """The clip's frames, each warped by its map (bilinear, the border reflected)."""
    for frame, A in zip(video.iter_frames(path), maps):
        yield cv2.warpAffine(
            frame, A, (frame.shape[1], frame.shape[0]), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("clip", type=Path)
    parser.add_argument("out", type=Path, help="the moved clip (H.264)")
    parser.add_argument("--roll-deg", type=float, default=12.0)
    parser.add_argument("--pan-fraction", type=float, default=0.06, help="pan amplitude, fraction of the frame's size")
    parser.add_argument("--zoom", type=float, default=1.25)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    info = video.video_info(args.clip)
    # a container's frame count is what its header claims (the kitchen clip claims 1051 of
    # 901): draw the path long enough for any clip; zip stops at the last decoded frame
    maps = head_motion(
        2 * info.num_frames + 1000,
        info.fps,
        info.width,
        info.height,
        args.roll_deg,
        args.pan_fraction,
        args.zoom,
        args.seed,
    )
    n = video.write_video(args.out, moved_frames(args.clip, maps), info.fps, crf=20)
    print(
        f"head_motion_clip {args.out} frames={n} roll_deg={args.roll_deg} pan_fraction={args.pan_fraction} zoom={args.zoom}"
    )


if __name__ == "__main__":
    main()
