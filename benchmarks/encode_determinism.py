"""Is H.264 encoding deterministic? The same frames encoded again and again, in several
processes at once, with x264's macroblock-tree rate control on (x264's default) and off
(what ``ego2robot.io.video`` uses); prints how many distinct bitstreams each gave.

    python benchmarks/encode_determinism.py [--encodes 5] [--processes 3]

Last line: ``encode distinct_default=<n> distinct_ours=<m>`` (1 = deterministic).
"""

from __future__ import annotations

import argparse
import hashlib
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from ego2robot.io.video import X264_PARAMS, _encode


def frames(n: int = 120, h: int = 240, w: int = 320) -> np.ndarray:
    """A moving textured scene: enough motion for the rate control to matter."""
    rng = np.random.default_rng(0)
    texture = rng.integers(0, 255, (h, 2 * w, 3), dtype=np.uint8)
    yy, xx = np.mgrid[0:h, 0:w]
    out = np.empty((n, h, w, 3), np.uint8)
    for t in range(n):
        out[t] = texture[:, 2 * t : 2 * t + w]
        out[t][(yy - 120) ** 2 + (xx - 40 - 2 * t) ** 2 < 900] = (200, 40, 40)
    return out


def encode(path: Path, video: np.ndarray, params: str) -> str:
    """The pipeline's own encoder (one thread, CRF 17, preset medium) with ``params``."""
    _encode(path, iter(video), 30.0, 17, "libx264", x264_params=params)
    return hashlib.sha256(path.read_bytes()).hexdigest()


def worker(encodes: int, params: str, work: Path) -> None:
    video = frames()
    for i in range(encodes):
        print(encode(work / f"{i}.mp4", video, params))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--encodes", type=int, default=5)
    parser.add_argument("--processes", type=int, default=3)
    parser.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.encodes, "" if args.worker[0] == "-" else args.worker[0], Path(args.worker[1]))
        return
    distinct = {}
    for name, params in (("default", "-"), ("ours", X264_PARAMS)):
        with tempfile.TemporaryDirectory() as tmp:
            procs = []
            for k in range(args.processes):
                (Path(tmp) / str(k)).mkdir()
                procs.append(
                    subprocess.Popen(
                        [
                            sys.executable,
                            __file__,
                            "--encodes",
                            str(args.encodes),
                            "--worker",
                            params,
                            str(Path(tmp) / str(k)),
                        ],
                        stdout=subprocess.PIPE,
                        text=True,
                    )
                )
            hashes = {h for p in procs for h in p.communicate()[0].split()}
        distinct[name] = len(hashes)
        print(
            f"{name:8s} x264-params={params}: {len(hashes)} distinct bitstream(s) from "
            f"{args.processes} x {args.encodes} encodes"
        )
    print(f"encode distinct_default={distinct['default']} distinct_ours={distinct['ours']}")


if __name__ == "__main__":
    main()
