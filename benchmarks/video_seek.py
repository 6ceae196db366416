"""How much faster is a frame late in a long video with ``iter_frames_at`` seeking to a
keyframe than with decoding everything before it (what ``iter_frames_at`` did before)?
A 3000-frame 320x240 H.264 video written with the pipeline's own writer (x264's default
GOP of up to 250 frames), both reads side by side in this process, best of ``--repeats``.

    python benchmarks/video_seek.py [--frames 3000] [--repeats 3]

Last line: ``video_seek late_frame_speedup=<x>`` (sequential time / seeking time).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from ego2robot.io import video


def frames(n: int, h: int = 240, w: int = 320):
    """A smooth texture panning right with a moving disc: realistic motion for the encoder."""
    rng = np.random.default_rng(0)
    texture = cv2.GaussianBlur(rng.integers(0, 255, (h, w + n, 3), dtype=np.uint8), (0, 0), 4)
    yy, xx = np.mgrid[0:h, 0:w]
    for t in range(n):
        frame = np.ascontiguousarray(texture[:, t : t + w])
        frame[(yy - h // 2) ** 2 + (xx - (3 * t) % w) ** 2 < 400] = (200, 40, 40)
        yield frame


def sequential(path: Path, index: int) -> np.ndarray:
    """The old ``iter_frames_at``: decode every frame up to ``index``."""
    for t, frame in enumerate(video.iter_frames(path)):
        if t == index:
            return frame
    raise IndexError(index)


def best(fn, repeats: int) -> tuple[float, np.ndarray]:
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return min(times), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    late = args.frames - 10
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "long.mp4"
        start = time.perf_counter()
        video.write_video(path, frames(args.frames), 30.0)
        print(
            f"wrote {args.frames} frames 320x240 in {time.perf_counter() - start:.1f} s "
            f"({path.stat().st_size / 1e6:.1f} MB)"
        )
        t_seq, a = best(lambda: sequential(path, late), args.repeats)
        t_seek, b = best(lambda: next(video.iter_frames_at(path, [late])), args.repeats)
        if not np.array_equal(a, b):
            raise SystemExit(f"frame {late}: seeking and sequential decoding differ")
        print(f"frame {late}: sequential {t_seq * 1e3:.1f} ms, seeking {t_seek * 1e3:.1f} ms (identical frames)")
        print(f"video_seek late_frame_speedup={t_seq / t_seek:.1f}")


if __name__ == "__main__":
    main()
