"""CPU time and peak memory per stage on a full-resolution (1920×1080) episode.

The synthetic source renders one episode at 1920×1080, 30 fps; it is written the way an
EgoDex download holds it (``<root>/part1/<task>/0.hdf5`` beside an MPEG-4 Part 2 ``0.mp4``,
camera-to-world poses with OpenCV axes in the HDF5, as ``../shared/notes/real-formats.md``
describes the release), and a copy of the repository runs ``snakemake --cores 2`` to the
exported datasets with the default ``params.yaml`` for that source (working resolution
``sources.<name>.max_side_px``). Every job's Snakemake ``benchmark:`` file gives its CPU
seconds and its peak RSS; per stage:

    throughput stage=<name> s_per_frame=<x> peak_gb=<y>

with ``s_per_frame`` the stage's CPU seconds per source frame, summed over morphologies for
the per-morphology stages (base, render, audit, export) and scaled to all 15 when
``--robots`` names fewer. The jobs that run once per dataset whatever its size (reach maps,
curation, report, manifests) are printed apart, as ``#`` lines: over EgoDex's 338k episodes
their cost per frame is nil, while with one episode their start-up would dominate it. The
last line:

    throughput total_s_per_frame=<x> peak_gb_max=<y> egodex_cpu_hours=<z>

``total_s_per_frame`` sums the stages (per-episode stages once, per-morphology stages 15
times). ``egodex_cpu_hours`` extrapolates to EgoDex's 829 hours at 30 fps.

``--baseline`` runs the same episode a second time at its source size
(``max_side_px: null``, what the Path A adapters did before the working size) and prints
``throughput source_size_over_working_ratio=<x>`` (its total over the working-size total).

``--duration-s`` sets the episode's length (default 8.8 s, EgoDex's mean episode). Rendering 1080p frames on the CPU is slow
(~0.6 s a frame), so an episode longer than ``--render-s`` plays the rendered stretch
forward and backward until it is long enough: the motion stays continuous, and memory,
which is what a long episode tests, does not care what the frames show.

    python benchmarks/throughput.py [--duration-s 8.8] [--robots panda,ur5e] [--baseline] [--keep DIR]
"""

from __future__ import annotations

import argparse
import csv
import shutil
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from fractions import Fraction
from pathlib import Path

import numpy as np

from ego2robot.evaluation.workspace import copy_repo, set_params

EGODEX_HOURS = 829.0  # EgoDex release (real-formats.md)
EGODEX_FPS = 30.0
ALL_MORPHOLOGIES = 15
PER_MORPHOLOGY = {"base", "render", "audit", "export"}
# Jobs run once per dataset (and morphology) whatever its size: with one episode their fixed
# start-up cost would be charged to its frames, while over EgoDex's 338k episodes it is nil.
ONCE_PER_DATASET = {"reach", "curate", "report", "manifests"}
ROBOT_SETS = ("arx1", "five", "ten", "all15")  # params.yaml robots.sets
JOINTS = (
    "Hand",
    "ThumbKnuckle",
    "ThumbIntermediateBase",
    "ThumbIntermediateTip",
    "ThumbTip",
    *[
        f"{f}Finger{p}"
        for f in ("Index", "Middle", "Ring", "Little")
        for p in ("Knuckle", "IntermediateBase", "IntermediateTip", "Tip")
    ],
)


def ping_pong(num_frames: int, period: int) -> np.ndarray:
    """Frame indices 0, 1, …, period−1, period−2, …, 1, 0, 1, … of length ``num_frames``."""
    if period < 2:
        return np.zeros(num_frames, int)
    cycle = np.concatenate([np.arange(period), np.arange(period - 2, 0, -1)])
    return cycle[np.arange(num_frames) % len(cycle)]


def write_egodex_episode(
    root: Path, duration_s: float, render_s: float, width: int, height: int, layout: str = "release"
) -> Path:
    """Render a synthetic one-hand episode and write it in EgoDex's ``release`` layout
    (``<root>/part1/<task>/0.hdf5``) or the ``flat`` one (``<root>/<task>/0.hdf5``)."""
    import av
    import h5py

    from ego2robot.sources.synthetic import generate

    fps = EGODEX_FPS
    cfg = {
        "seed": 0,
        "width": width,
        "height": height,
        "fps": fps,
        "fovy_deg": 70.0,
        "duration_s": min(duration_s, render_s),
        "episodes": {"right": 1, "left": 0, "bimanual": 0},
    }
    episode = generate(cfg, "throughput", "right-000")
    n = int(round(duration_s * fps))
    order = ping_pong(n, episode.meta.num_frames)
    folder = (root / "part1" if layout == "release" else root) / "synthetic_pick_place"
    folder.mkdir(parents=True)
    with h5py.File(folder / "0.hdf5", "w") as h5:
        h5["camera/intrinsic"] = np.asarray(episode.meta.K, np.float32)
        h5["transforms/camera"] = episode.animation.T_world_cam[order].astype(np.float32)
        world = episode.animation.keypoints_world("right")[order]
        for j, name in enumerate(JOINTS):
            pose = np.tile(np.eye(4, dtype=np.float32), (n, 1, 1))
            pose[:, :3, 3] = world[:, j]
            h5[f"transforms/right{name}"] = pose
            h5[f"confidences/right{name}"] = np.full(n, 0.95, np.float32)
        h5.attrs.update(
            {
                "task": "synthetic_pick_place",
                "llm_description": episode.meta.instruction,
                "llm_description2": "None",
                "llm_type": "reset",
                "session_name": "throughput",
            }
        )
    with av.open(str(folder / "0.mp4"), "w") as container:  # MPEG-4 Part 2, as EgoDex ships
        stream = container.add_stream("mpeg4", rate=Fraction(int(fps)))
        stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
        stream.options = {"qscale": "3"}
        for t in order:
            frame = av.VideoFrame.from_ndarray(episode.rendered.rgb[t], format="rgb24")
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return folder / "0.hdf5"


def read_benchmarks(repo: Path) -> dict[str, list[dict[str, float]]]:
    """Per stage (first folder under logs/benchmarks), the rows of its jobs' TSV files."""
    rows: dict[str, list[dict[str, float]]] = defaultdict(list)
    for tsv in sorted((repo / "logs" / "benchmarks").rglob("*.tsv")):
        stage = tsv.relative_to(repo / "logs" / "benchmarks").parts[0].removesuffix(".tsv")
        with tsv.open() as handle:
            for row in csv.DictReader(handle, delimiter="\t"):
                rows[stage].append(
                    {
                        k: float(v)
                        for k, v in row.items()
                        if k in ("s", "max_rss", "cpu_time") and v not in ("", "NA", "-")
                    }
                )
    return rows


def run_workflow(repo: Path, egodex_root: Path, robots: str, cores: int, updates: dict | None = None) -> dict:
    """Run the workflow in ``repo`` on the EgoDex-layout episode; its per-stage figures."""
    use = robots if robots in ROBOT_SETS else robots.split(",")
    set_params(
        repo,
        {
            "sources": {
                "synthetic": {"enabled": False},
                "egodex": {"enabled": True, "path": str(egodex_root), **(updates or {})},
            },
            "robots": {"use": use},
        },
    )
    start = time.perf_counter()
    result = subprocess.run(
        [sys.executable, "-m", "snakemake", "--cores", str(cores), "--quiet", "rules"],
        cwd=repo,
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - start
    if result.returncode != 0:
        sys.stderr.write(result.stdout[-4000:] + result.stderr[-4000:])
        raise SystemExit(f"snakemake failed (exit {result.returncode}); logs under {repo / 'logs'}")
    from ego2robot.io.episode import read_meta

    (episode_dir,) = (repo / "data" / "episodes" / "egodex").iterdir()
    meta = read_meta(episode_dir)
    morphologies = len(list((repo / "data" / "robot" / "egodex" / episode_dir.name).iterdir()))
    stages, once, total, peak_max = {}, {}, 0.0, 0.0
    for stage, rows in sorted(read_benchmarks(repo).items()):
        cpu = sum(r.get("cpu_time", r["s"]) for r in rows)
        peak = max(r.get("max_rss", 0.0) for r in rows) / 1024.0  # MiB → GiB
        peak_max = max(peak_max, peak)
        if stage in ONCE_PER_DATASET:
            once[stage] = (cpu, peak)
            continue
        scale = ALL_MORPHOLOGIES / morphologies if stage in PER_MORPHOLOGY else 1.0
        stages[stage] = (cpu * scale / meta.num_frames, peak)
        total += stages[stage][0]
    return {
        "meta": meta,
        "morphologies": morphologies,
        "wall": wall,
        "stages": stages,
        "once": once,
        "total": total,
        "peak_max": peak_max,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--duration-s", type=float, default=8.8, help="episode length (default 8.8 s, EgoDex's mean: 829 h / 338k)"
    )
    parser.add_argument(
        "--render-s", type=float, default=4.0, help="seconds actually rendered (longer episodes ping-pong)"
    )
    parser.add_argument("--size", default="1920x1080", help="source video size (default 1920x1080)")
    parser.add_argument("--robots", default="all15", help="a robots set name or comma-separated morphologies")
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--layout", choices=("release", "flat"), default="release", help="EgoDex folder layout")
    parser.add_argument(
        "--baseline", action="store_true", help="also run at the source size (max_side_px: null) and print the ratio"
    )
    parser.add_argument("--keep", type=Path, default=None, help="run in this folder and keep it")
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    tmp = Path(tempfile.mkdtemp() if args.keep is None else args.keep)
    try:
        start = time.perf_counter()
        write_egodex_episode(tmp / "egodex", args.duration_s, args.render_s, width, height, args.layout)
        print(
            f"# setup: rendered and wrote the {width}x{height} EgoDex-layout episode in {time.perf_counter() - start:.0f} s",
            flush=True,
        )
        runs = {"working": run_workflow(copy_repo(tmp / "repo", shipped=True), tmp / "egodex", args.robots, args.cores)}
        if args.baseline:
            runs["source size"] = run_workflow(
                copy_repo(tmp / "repo-source-size", shipped=True),
                tmp / "egodex",
                args.robots,
                args.cores,
                {"max_side_px": None},
            )
        for name, run in runs.items():
            meta = run["meta"]
            print(
                f"# {name}: {meta.num_frames} source frames at {meta.width}x{meta.height}, {run['morphologies']} "
                f"morphologies, snakemake wall {run['wall']:.0f} s on {args.cores} cores"
            )
            for stage, (cpu, peak) in run["once"].items():
                print(f"# {name}: once per dataset: stage={stage} cpu_s={cpu:.1f} peak_gb={peak:.2f}")
        if args.baseline:
            base = runs["source size"]
            for stage, (s_per_frame, peak) in base["stages"].items():
                print(f"# source size: stage={stage} s_per_frame={s_per_frame:.3f} peak_gb={peak:.2f}")
            print(f"# source size: total_s_per_frame={base['total']:.2f} peak_gb_max={base['peak_max']:.2f}")
            print(f"throughput source_size_over_working_ratio={base['total'] / runs['working']['total']:.2f}")
        run = runs["working"]
        for stage, (s_per_frame, peak) in run["stages"].items():
            print(f"throughput stage={stage} s_per_frame={s_per_frame:.3f} peak_gb={peak:.2f}")
        hours = run["total"] * EGODEX_HOURS * EGODEX_FPS  # s/frame × frames / (s/h)
        print(
            f"throughput total_s_per_frame={run['total']:.2f} peak_gb_max={run['peak_max']:.2f} egodex_cpu_hours={hours:.0f}"
        )
    finally:
        if args.keep is None:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
