"""Path B on real clips: the share of frames with a tracked hand, and the cost per frame.

Per clip (default: both videos in ``../shared/data/``; ``--videos`` for others), at the
video source's working size (``--max-side-px``, 640 as ``params.yaml``'s source ships) and
cut at ``--max-duration-s``, the hands stage as the workflow runs it
(:func:`ego2robot.hands.stage.detect_hands` then
:func:`~ego2robot.hands.stage.tracks_from_detections` with ``params.yaml``'s ``hands`` and
``masks`` sections, so the A.1 mask filter runs the visual segmenter; ``--no-mask-filter``
leaves it out; ``--no-recover`` turns off the estimator's second look, the baseline):

- ``detected_share``: frames where the per-frame estimator reports any hand;
- ``tracked_share``: frames where a hand is tracked (``valid``) after association, the
  mask filter and the jump filter;
- ``ms_per_frame``: wall time of the whole stage per frame, and where it goes: ``detect``
  (the estimator), ``mask`` (the mask filter's segmentation), ``temporal`` (the L-BFGS
  optimisation), ``rest`` (association, lift, jump filter);
- ``curated_share`` (only with ``--curated``): computing it needs the whole workflow, so
  a copy of the repository runs ``snakemake all`` on the clips like
  ``benchmarks/real_visual.py`` does (``robots.use`` = ``--robots``, default ``panda``) and
  the share is the clip's frames that lie in one of its episodes and carry no L1 reason in
  ``data/curate/my_videos/<morphology>/frames.parquet`` for the first morphology, with the
  L1 reasons of the dropped frames as ``#`` lines. Without ``--curated`` it is printed as
  ``nan``. ``--keep DIR`` keeps the run; ``--workdir DIR`` measures a kept run, and with
  ``--update`` first copies the working tree over it and lets Snakemake rerun what changed.

``--sheet DIR`` writes, per clip, a PNG of evenly spaced frames with the tracked keypoints
drawn (green: kept, red: detected but dropped by the filters), to check by eye that the
tracked hands are real hands.

The last line holds the medians over clips:

    path_b tracked_share=<x> curated_share=<y> ms_per_frame=<z>

    python benchmarks/path_b.py [--videos A.mp4 ...] [--max-duration-s 8] [--no-mask-filter]
        [--mask-filter-max-side-px 480] [--distortion '{"model": "fisheye"}' --fovy-deg 60]
        [--sheet DIR] [--curated [--robots panda] [--cores 2] [--keep DIR]]
        [--workdir DIR [--update]] [--curated-only]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from ego2robot import config
from ego2robot.evaluation import sheets, workspace
from ego2robot.evaluation.completion import VIDEO_SOURCE as SOURCE
from ego2robot.hands import stage
from ego2robot.sources import video as video_source
from ego2robot.sources.common import safe_id

PARAMS = config.load_params()
DEFAULT_VIDEOS = workspace.REAL_CLIPS
L1_REASONS = {
    "no_hand",
    "ik_error",
    "robot_not_visible",
    "self_collision",
    "cross_arm_contacts",
    "robot_mask_too_large",
    "person_visible",
    "unstable_short_run",
}


class Timer:
    """Wraps a module attribute (a function) and adds its wall time to ``seconds``."""

    def __init__(self, module: object, name: str) -> None:
        self.module, self.name, self.seconds = module, name, 0.0
        self.original = getattr(module, name)

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return self.original(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - start

        setattr(module, name, timed)

    def restore(self) -> None:
        setattr(self.module, self.name, self.original)


def measure_clip(
    path: Path, max_side_px: int, max_duration_s: float | None, mask_filter: bool, distortion: dict | None = None
) -> dict:
    cfg = {"max_side_px": max_side_px, "max_duration_s": max_duration_s, "distortion": distortion}
    hands = PARAMS["hands"]
    stream = video_source.open_video(cfg, path, hands["default_fovy_deg"])
    start = time.perf_counter()
    detections, size = stage.detect_hands(stream.frames(), hands)
    detect_s = time.perf_counter() - start
    timers = [Timer(stage, "_mask_filter"), Timer(stage, "optimise_track")]
    try:
        start = time.perf_counter()
        tracks = stage.tracks_from_detections(
            detections, stream.frames, size, stream.K, hands, PARAMS["masks"] if mask_filter else None
        )
        track_s = time.perf_counter() - start
    finally:
        for timer in timers:
            timer.restore()
    n = len(detections)
    tracked = np.zeros(n, bool)
    for track in tracks.values():
        tracked |= track["valid"]
    mask_s, temporal_s = timers[0].seconds, timers[1].seconds
    return {
        "frames": n,
        "detected_share": float(np.mean([len(d) > 0 for d in detections])) if n else 0.0,
        "tracked_share": float(tracked.mean()) if n else 0.0,
        "tracked": tracked,
        "tracks": tracks,
        "detections": detections,
        "stream": stream,
        "ms": {
            "total": 1000 * (detect_s + track_s) / max(n, 1),
            "detect": 1000 * detect_s / max(n, 1),
            "mask": 1000 * mask_s / max(n, 1),
            "temporal": 1000 * temporal_s / max(n, 1),
            "rest": 1000 * (track_s - mask_s - temporal_s) / max(n, 1),
        },
    }


def runs_of(mask: np.ndarray) -> list[int]:
    """Lengths of the runs of True in ``mask``."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1))


def draw(frame: np.ndarray, uv: np.ndarray, colour: tuple[int, int, int]) -> None:
    for a, b in sheets.HAND_LINES:
        cv2.line(frame, tuple(int(v) for v in uv[a]), tuple(int(v) for v in uv[b]), colour, 2)
    for p in uv:
        cv2.circle(frame, tuple(int(v) for v in p), 3, colour, -1)


def contact_sheet(result: dict, out: Path, rows: int = 4, cols: int = 4) -> None:
    """Evenly spaced frames with a detection or a track, keypoints drawn (green kept, red dropped)."""
    n = result["frames"]
    candidates = [t for t in range(n) if result["tracked"][t] or result["detections"][t]]
    picks = (
        set(candidates[int(i)] for i in np.linspace(0, len(candidates) - 1, min(rows * cols, len(candidates))))
        if candidates
        else set()
    )
    tiles = []
    for t, frame in enumerate(result["stream"].frames()):
        if t not in picks:
            continue
        frame = np.ascontiguousarray(frame[..., ::-1])
        kept = [tr["keypoints_2d"][t] for tr in result["tracks"].values() if tr["valid"][t]]
        for det in result["detections"][t]:
            if not any(np.abs(det.keypoints_2d - k).max() < 1.0 for k in kept):
                draw(frame, det.keypoints_2d, (0, 0, 255))
        for k in kept:
            draw(frame, k, (0, 255, 0))
        cv2.putText(frame, str(t), (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2)
        scale = 320 / frame.shape[1]
        tiles.append(cv2.resize(frame, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA))
    if not tiles:
        return
    blank = np.zeros_like(tiles[0])
    tiles += [blank] * (-len(tiles) % cols)
    grid = np.vstack([np.hstack(tiles[r * cols : (r + 1) * cols]) for r in range(len(tiles) // cols)])
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), grid)


def configure_workdir(
    repo: Path, videos_folder: Path, max_duration_s: float | None, robots: list[str], distortion: dict | None
) -> None:
    """The clips as the copy's only (video) source, with this run's hands settings."""
    workspace.set_params(
        repo,
        {
            "sources": {
                "synthetic": {"enabled": False},
                SOURCE: {
                    "enabled": True,
                    "path": str(videos_folder),
                    "max_duration_s": max_duration_s,
                    "distortion": distortion,
                },
            },
            "robots": {"use": robots},
            "hands": {"default_fovy_deg": PARAMS["hands"]["default_fovy_deg"]},
        },
    )


def update_workdir(repo: Path) -> None:
    """Copy the working tree's files over a kept run's copy (``--update``): Snakemake then
    reruns only the jobs whose code or parameters changed."""
    workspace.copy_tree_files(repo)


def curated_shares(repo: Path, videos: list[Path]) -> dict[str, float]:
    """Per clip name, the share of its frames kept by L1 in a finished run (module docstring),
    with the L1 reasons of the frames dropped printed as ``#`` lines."""
    import collections

    import pyarrow.parquet as pq

    morphology = workspace.first_morphology(repo)
    frames_file = repo / "data" / "curate" / SOURCE / morphology / "frames.parquet"
    if not frames_file.is_file():
        print(f"# no {frames_file.relative_to(repo)}: curation did not run")
        return {safe_id(clip.stem): float("nan") for clip in videos}
    table = pq.read_table(frames_file).to_pylist()
    out = {}
    for clip in videos:
        name = safe_id(clip.stem)
        meta_file = repo / "data" / "hands" / SOURCE / name / "episode.json"
        segments_file = repo / "data" / "segments" / SOURCE / f"{name}.json"
        if not meta_file.is_file() or not segments_file.is_file():
            out[name] = float("nan")
            continue
        total = json.loads(meta_file.read_text())["num_frames"]
        segments = json.loads(segments_file.read_text())["segments"]
        episodes = {s["episode"] for s in segments}
        rows = [row for row in table if row["episode"] in episodes]
        kept = sum(1 for row in rows if not L1_REASONS & set(row["reasons"] or []))
        reasons = collections.Counter(r for row in rows for r in (row["reasons"] or []) if r in L1_REASONS)
        print(
            f"# {name}: {len(segments)} episode(s), lengths {[s['end_frame'] - s['start_frame'] for s in segments]}; "
            f"L1 reasons among {len(rows)} frames: {dict(reasons.most_common())}"
        )
        out[name] = kept / total if total else float("nan")
    return out


def run_curated(args: argparse.Namespace, videos: list[Path]) -> dict[str, float]:
    """``curated_shares`` of a fresh workflow run (a temporary copy, or ``--keep DIR``), or
    of a kept one (``--workdir DIR``, brought up to date first with ``--update``)."""
    import shutil

    if args.workdir is not None:
        repo = args.workdir / "repo"
        if args.update:
            update_workdir(repo)
            configure_workdir(repo, args.workdir / "videos", args.max_duration_s, args.robots, args.distortion)
            workspace.run_snakemake(repo, ["all"], args.cores, "path_b_snakemake.log")
        return curated_shares(repo, videos)
    work = Path(tempfile.mkdtemp(prefix="path_b_")) if args.keep is None else args.keep
    try:
        repo = workspace.video_source_repo(work, videos, args.max_duration_s, args.robots, SOURCE)
        print(f"# workflow: {workspace.describe_tree()}, copied to {repo}", flush=True)
        configure_workdir(repo, work / "videos", args.max_duration_s, args.robots, args.distortion)
        workspace.run_snakemake(repo, ["all"], args.cores, "path_b_snakemake.log")
        return curated_shares(repo, videos)
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--videos", type=Path, nargs="+", default=DEFAULT_VIDEOS)
    parser.add_argument("--max-duration-s", type=float, default=None)
    parser.add_argument("--max-side-px", type=int, default=640)
    parser.add_argument("--no-mask-filter", action="store_true", help="leave out A.1's mask filter (the segmenter)")
    parser.add_argument(
        "--no-recover",
        action="store_true",
        help="the estimator without its second look (hands.settings.builtin.recover: false), the baseline",
    )
    parser.add_argument(
        "--mask-filter-max-side-px",
        type=int,
        default=None,
        help="the mask filter's working size (hands.mask_filter_max_side_px); 480, the masks stage's, is the baseline",
    )
    parser.add_argument(
        "--distortion",
        type=json.loads,
        default=None,
        help='the source\'s lens as JSON, e.g. \'{"model": "fisheye"}\' (sources.<name>.distortion; default none)',
    )
    parser.add_argument(
        "--fovy-deg", type=float, default=None, help="hands.default_fovy_deg (the uncalibrated lens's field of view)"
    )
    parser.add_argument("--sheet", type=Path, default=None, help="write a keypoint contact sheet per clip here")
    parser.add_argument("--curated", action="store_true", help="run the workflow for curated_share (slow)")
    parser.add_argument("--keep", type=Path, default=None, help="run the workflow in this (new) folder and keep it")
    parser.add_argument("--workdir", type=Path, default=None, help="curated_share of a kept run (a --keep folder)")
    parser.add_argument(
        "--update", action="store_true", help="with --workdir: copy the working tree over it and rerun what changed"
    )
    parser.add_argument("--curated-only", action="store_true", help="skip the tracked_share pass (printed as nan)")
    parser.add_argument("--robots", nargs="+", default=["panda"])
    parser.add_argument("--cores", type=int, default=2)
    args = parser.parse_args()
    if args.no_recover:
        PARAMS["hands"]["settings"].setdefault("builtin", {})["recover"] = False
    if args.fovy_deg is not None:
        PARAMS["hands"]["default_fovy_deg"] = args.fovy_deg
    if args.mask_filter_max_side_px is not None:
        PARAMS["hands"]["mask_filter_max_side_px"] = args.mask_filter_max_side_px
    videos = [v for v in args.videos if v.is_file()]
    if not videos:
        sys.exit(f"no video found among {args.videos}")
    tracked, ms = [], []
    for path in [] if args.curated_only else videos:
        r = measure_clip(path, args.max_side_px, args.max_duration_s, not args.no_mask_filter, args.distortion)
        runs = runs_of(r["tracked"])
        t = r["ms"]
        print(
            f"{path.name}: frames={r['frames']} detected_share={r['detected_share']:.3f} "
            f"tracked_share={r['tracked_share']:.3f} runs={len(runs)} median_run={np.median(runs) if runs else 0:.0f} "
            f"ms_per_frame={t['total']:.1f} (detect {t['detect']:.1f}, mask {t['mask']:.1f}, "
            f"temporal {t['temporal']:.1f}, rest {t['rest']:.1f})",
            flush=True,
        )
        if args.sheet:
            contact_sheet(r, args.sheet / f"{safe_id(path.stem)}.png")
        tracked.append(r["tracked_share"])
        ms.append(t["total"])
    curated = float("nan")
    if args.curated or args.workdir is not None:
        shares = run_curated(args, videos)
        for name, share in shares.items():
            print(f"{name}: curated_share={share:.3f}")
        curated = float(np.nanmedian(list(shares.values()))) if shares else float("nan")
    tracked_median = float(np.median(tracked)) if tracked else float("nan")
    ms_median = float(np.median(ms)) if ms else float("nan")
    print(f"path_b tracked_share={tracked_median:.3f} curated_share={curated:.3f} ms_per_frame={ms_median:.1f}")


if __name__ == "__main__":
    main()
