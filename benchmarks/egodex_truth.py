"""Path B judged against EgoDex's mocap: the hands estimated from the raw video, the gripper
tracks made from them, against the recorded hands Path B never sees (docs/path-b.md,
"Judged against EgoDex's mocap").

For every EgoDex episode under FOLDER (default ``../shared/data/egodex``; the adapter's
layouts), a copy of the repository (``ego2robot.evaluation.workspace.copy_repo``, the shipped ``params.yaml``
with ``--set`` overrides) gets two sources over the same files and runs its own rules:

- ``egodex`` (Path A, the ``egodex`` adapter) → ``ingest`` and ``action_episode``: the
  recorded hands in the camera frame at the working size (``episode.json``'s K, the truth
  below) and Path A's gripper track;
- ``egodex_video`` (Path B, ``adapter: video``, the episodes' MP4s under their episode ids,
  ``intrinsics`` = the file's ``camera/intrinsic``) → ``hands_video``: the tracked hands.
  Path B's gripper track is the action stage's own function on that folder
  (:func:`ego2robot.action.stage.align_episode`, ``params.yaml``'s ``action``), which is
  what ``action_episode`` runs on each of its segments.

Both sources work at ``--max-side-px`` (640, the size the sources ship with). Per hand, with
:mod:`ego2robot.evaluation.hand_truth` (its docstring defines each figure): in-view frames,
tracked share of them, swaps, 2D wrist error (px), ray angle (°), depth ratio and 3D error
of the wrist and of the knuckles, TCP and width error against Path A (cm, camera frame, the
frames both tracks detect). Then what bounds them, from the workflow's own landmarker run
again on the episode video (non-recovered detections, each matched to the recorded hand
whose projection is nearest): the offset of the projected recorded joints from the
landmarker's (px and % of the width: what Path A's renders inherit), the size of the hand in
the picture over its projection, and the depth of the knuckles measured by parallax
(:func:`~ego2robot.evaluation.hand_truth.parallax_depth`: the landmarker's knuckles of a hand
that stands still, triangulated with the recorded head motion) against the recorded and the
estimated depth on the same frames.

The last two lines (medians over hands; ``swaps`` is the sum):

    egodex_bounds proj_offset_px= proj_offset_pct= proj_scale= tcp_a_pct= knuckle_depth_ratio= parallax_frames= parallax_recorded_ratio= parallax_estimated_ratio=
    egodex_truth tracked_in_view= swaps= depth_ratio_median= wrist_cm_median= tcp_cm_median= width_cm_median=

    python benchmarks/egodex_truth.py [FOLDER] [--max-side-px 640] [--cores 2] [--keep DIR]
        [--workdir DIR] [--set KEY=VALUE ...] [--sheet DIR]

``--sheet DIR`` draws, per episode, evenly spaced frames with the recorded hands projected
(red left, magenta right) and Path B's (green left, cyan right).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import h5py
import numpy as np
import yaml

from ego2robot.action.stage import align_episode
from ego2robot.action.trajectory import keypoints_to_world
from ego2robot.evaluation import hand_truth, sheets, workspace
from ego2robot.evaluation.landmarks import landmarker_joints
from ego2robot.geometry.camera import project
from ego2robot.io import episode as episode_io
from ego2robot.io import tables, video
from ego2robot.sources import egodex

DEFAULT_FOLDER = workspace.SHARED_DATA / "egodex"
PATH_A, PATH_B = "egodex", "egodex_video"
SIDES = ("left", "right")


def prepare(work: Path, folder: Path, max_side_px: int, overrides: dict) -> tuple[Path, list[str]]:
    """A copy of the repository in ``work/repo`` with the two sources over ``folder``; the
    episode ids."""
    episodes = egodex.episode_files({"path": str(folder)})
    videos = work / "videos"
    videos.mkdir(parents=True)
    intrinsics = None
    for name, files in episodes.items():
        hdf5, mp4 = files[0], files[-1]
        (videos / f"{name}.mp4").symlink_to(Path(mp4).resolve())
        with h5py.File(hdf5, "r") as h5:
            K = np.asarray(h5["camera/intrinsic"][()], float)
        this = {"fx": float(K[0, 0]), "fy": float(K[1, 1]), "cx": float(K[0, 2]), "cy": float(K[1, 2])}
        if intrinsics not in (None, this):
            raise SystemExit(
                f"{hdf5}: intrinsics {this} differ from the other episodes' {intrinsics}; run one folder per K"
            )
        intrinsics = this
    repo = workspace.copy_repo(work / "repo", shipped=True)
    workspace.set_params(
        repo,
        {
            "sources": {
                "synthetic": {"enabled": False},
                PATH_A: {"enabled": True, "path": str(folder), "max_side_px": max_side_px},
                PATH_B: {
                    "adapter": "video",
                    "enabled": True,
                    "path": str(videos),
                    "speed_factor": 0.6,
                    "task": None,
                    "intrinsics": intrinsics,
                    "distortion": None,
                    "camera_motion": "estimate",
                    "max_side_px": max_side_px,
                    "max_duration_s": None,
                },
            },
            "robots": {"use": ["panda"]},
        },
    )
    if overrides:
        workspace.set_params(repo, overrides)
        print(f"# params.yaml overrides (--set): {json.dumps(overrides)}", flush=True)
    return repo, sorted(episodes)


def run_rules(repo: Path, episodes: list[str], cores: int) -> None:
    """The workflow's ``ingest``, ``action_episode`` (Path A) and ``hands_video`` (Path B)
    jobs of every episode."""
    targets = [f"data/hands/{PATH_B}/{e}" for e in episodes] + [
        f"data/action/{PATH_A}/{e}/gripper.parquet" for e in episodes
    ]
    workspace.run_snakemake(repo, targets, cores, "egodex_truth_snakemake.log", label="", tail_lines=30)


def run_in_process(work: Path, folder: Path, max_side_px: int, params: dict) -> list[str]:
    """The same outputs as :func:`run_rules`, under ``work/data/``, from the stage functions
    those rules call (the egodex adapter's ingest, the action stage, ``run_hands`` with the
    mask filter as ``hands_video`` runs it), without a copy of the repository or Snakemake:
    for the tests. The episode ids."""
    from ego2robot import config
    from ego2robot.action import stage as action_stage
    from ego2robot.hands.stage import run_hands

    episodes = egodex.episode_files({"path": str(folder)})
    videos = work / "videos"
    videos.mkdir(parents=True, exist_ok=True)
    masks = config.mask_filter_params(params["masks"], params["hands"]["mask_filter_max_side_px"])
    for name, files in sorted(episodes.items()):
        link = videos / f"{name}.mp4"
        if not link.exists():
            link.symlink_to(Path(files[-1]).resolve())
        with h5py.File(files[0], "r") as h5:
            K = np.asarray(h5["camera/intrinsic"][()], float)
        episode_dir = work / "data" / "episodes" / PATH_A / name
        egodex.ingest({"path": str(folder), "max_side_px": max_side_px}, PATH_A, name, episode_dir)
        action_dir = work / "data" / "action" / PATH_A / name
        action_dir.mkdir(parents=True, exist_ok=True)
        action_stage.run(episode_dir, action_dir / "gripper.parquet", params["action"])
        cfg = {
            "path": str(videos),
            "intrinsics": {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]},
            "max_side_px": max_side_px,
            "camera_motion": "estimate",
            "task": None,
            "distortion": None,
            "max_duration_s": None,
        }
        run_hands(PATH_B, name, cfg, params["hands"], work / "data" / "hands" / PATH_B / name, masks)
    return sorted(episodes)


def _hands(folder: Path) -> tuple[episode_io.EpisodeMeta, np.ndarray, dict[str, dict[str, np.ndarray]]]:
    meta = episode_io.read_meta(folder)
    camera = tables.camera_poses(tables.read_table(folder / "camera.parquet", tables.CAMERA_SCHEMA))
    table = tables.read_table(folder / "hands.parquet", tables.HANDS_SCHEMA)
    return meta, camera, {side: tables.hand_arrays(table, side, meta.num_frames) for side in meta.hands}


def _grippers(folder: Path, params: dict) -> dict[str, object]:
    return {trajectory.side: trajectory for trajectory in align_episode(folder, params)}


def _gripper_file(path: Path) -> dict[str, dict[str, np.ndarray]]:
    table = tables.read_table(path, tables.GRIPPER_SCHEMA)
    return {
        side: tables.gripper_arrays(table, side) for side in SIDES if len(tables.gripper_arrays(table, side)["frame"])
    }


def measure_episode(repo: Path, name: str, params: dict) -> list[dict]:
    a_dir, b_dir = repo / "data" / "episodes" / PATH_A / name, repo / "data" / "hands" / PATH_B / name
    if not (a_dir / "hands.parquet").is_file() or not (b_dir / "hands.parquet").is_file():
        print(f"# {name}: missing workflow output ({a_dir if not (a_dir / 'hands.parquet').is_file() else b_dir})")
        return []
    meta_a, camera_a, recorded = _hands(a_dir)
    meta_b, _, estimated = _hands(b_dir)
    if (meta_a.width, meta_a.height) != (meta_b.width, meta_b.height) or not np.allclose(meta_a.K, meta_b.K, atol=1e-3):
        raise SystemExit(f"{name}: Path A and Path B episodes differ in size or K ({meta_a.K} vs {meta_b.K})")
    K, size = np.asarray(meta_a.K), (meta_a.width, meta_a.height)
    truth = {side: np.where(arr["valid"][:, None, None], arr["keypoints"], np.nan) for side, arr in recorded.items()}
    grippers_a = _gripper_file(repo / "data" / "action" / PATH_A / name / "gripper.parquet")
    grippers_b = _grippers(b_dir, params["action"])
    joints = landmarker_joints(meta_a, a_dir, truth, params["hands"])
    rows = []
    for side in truth:
        other = next((truth[s] for s in truth if s != side), None)
        if side in estimated:
            est, valid = estimated[side]["keypoints"], estimated[side]["valid"]
        else:
            est, valid = np.full_like(truth[side], np.nan), np.zeros(meta_a.num_frames, bool)
        figures = hand_truth.compare_hand(side, est, valid, truth[side], other, K, size)
        tcp_cm = width_cm = float("nan")
        if side in grippers_a and side in grippers_b:
            ga, gb = grippers_a[side], grippers_b[side]
            tcp_cm, width_cm, _ = hand_truth.compare_grippers(
                ga["position_cam"], ga["width"], ga["detected"], gb.position_cam, gb.width, gb.detected
            )
        tcp_a_px = tcp_b_px = float("nan")
        seen_tcp = 0.5 * (joints[side][:, 4] + 0.7 * joints[side][:, 8] + 0.3 * joints[side][:, 12])
        with np.errstate(invalid="ignore"):
            if side in grippers_a:
                ga = grippers_a[side]
                off = np.linalg.norm(project(ga["position_cam"], K) - seen_tcp, axis=1)[ga["detected"]]
                tcp_a_px = _nanmedian(list(off))
            if side in grippers_b:
                gb = grippers_b[side]
                off = np.linalg.norm(project(gb.position_cam, K) - seen_tcp, axis=1)[gb.detected]
                tcp_b_px = _nanmedian(list(off))
        have = np.isfinite(joints[side]).all(axis=(1, 2)) & np.isfinite(truth[side]).all(axis=(1, 2))
        bound = hand_truth.projection_offsets(truth[side][have], joints[side][have], K)
        world = keypoints_to_world(np.nan_to_num(truth[side]), camera_a)
        world[~np.isfinite(truth[side]).all(axis=(1, 2))] = np.nan
        parallax = hand_truth.parallax_depth(joints[side], world, camera_a, K)
        knuckles = list(hand_truth.KNUCKLES)
        ratio_rec = [truth[side][t, knuckles, 2].mean() / z for t, z in parallax]
        ratio_est = [est[t, knuckles, 2].mean() / z for t, z in parallax if valid[t]]
        rows.append(
            {
                "episode": name,
                "figures": figures,
                "tcp_cm": tcp_cm,
                "width_cm": width_cm,
                "bound": bound,
                "tcp_a_px": tcp_a_px,
                "tcp_b_px": tcp_b_px,
                "width_px": size[0],
                "parallax": len(parallax),
                "parallax_recorded": float(np.median(ratio_rec)) if ratio_rec else float("nan"),
                "parallax_estimated": float(np.median(ratio_est)) if ratio_est else float("nan"),
            }
        )
    return rows


def contact_sheet(repo: Path, name: str, out: Path, frames_shown: int = 6) -> Path:
    """A PNG of evenly spaced frames of one episode: the recorded hands projected through K
    (red: left, magenta: right), Path B's tracked hands (green: left, cyan: right), to see
    where each sits on the real hand."""
    import cv2

    meta, _, recorded = _hands(repo / "data" / "episodes" / PATH_A / name)
    _, _, estimated = _hands(repo / "data" / "hands" / PATH_B / name)
    K = np.asarray(meta.K)
    picks = set(np.linspace(0, meta.num_frames - 1, frames_shown).astype(int).tolist())
    tiles = []
    for t, frame in enumerate(video.iter_frames(repo / "data" / "episodes" / PATH_A / name / "rgb.mp4")):
        if t not in picks:
            continue
        image = cv2.cvtColor(frame, cv2.COLOR_RGB2BGR)
        for hands, colours, width in (
            (recorded, {"left": (0, 0, 255), "right": (255, 0, 255)}, 2),
            (estimated, {"left": (0, 255, 0), "right": (255, 255, 0)}, 1),
        ):
            for side, arrays in hands.items():
                if not arrays["valid"][t]:
                    continue
                uv = project(arrays["keypoints"][t], K)
                if not np.isfinite(uv).all():
                    continue
                for a, b in sheets.HAND_LINES:
                    cv2.line(image, tuple(np.int32(uv[a])), tuple(np.int32(uv[b])), colours[side], width, cv2.LINE_AA)
        label = f"{name} t={t}"
        cv2.rectangle(image, (0, 0), (12 + 9 * len(label), 24), (0, 0, 0), -1)
        cv2.putText(image, label, (6, 17), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(image)
    columns = 3
    while len(tiles) % columns:
        tiles.append(np.zeros_like(tiles[0]))
    sheet = np.vstack([np.hstack(tiles[i : i + columns]) for i in range(0, len(tiles), columns)])
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.png"
    cv2.imwrite(str(path), sheet)
    return path


def _nanmedian(values: list[float]) -> float:
    values = [v for v in values if np.isfinite(v)]
    return float(np.median(values)) if values else float("nan")


def report(rows: list[dict]) -> None:
    print(
        "episode hand in_view tracked swaps wrist_px ray_deg depth_ratio wrist_cm knuckle_ratio knuckle_cm tcp_cm "
        "width_cm | proj_px proj_pct proj_scale tcp_a_px tcp_b_px parallax_n parallax_recorded parallax_estimated"
    )
    for row in rows:
        f, b = row["figures"], row["bound"]
        print(
            f"{row['episode']} {f.side} {f.in_view} {f.tracked_in_view:.3f} {f.swaps} {f.wrist_px:.1f} {f.ray_deg:.1f} "
            f"{f.depth_ratio:.2f} {f.wrist_cm:.1f} {f.knuckle_depth_ratio:.2f} {f.knuckle_cm:.1f} {row['tcp_cm']:.1f} "
            f"{row['width_cm']:.1f} | {b.offset_px:.1f} {100 * b.offset_px / row['width_px']:.2f} {b.scale:.2f} "
            f"{row['tcp_a_px']:.1f} {row['tcp_b_px']:.1f} "
            f"{row['parallax']} {row['parallax_recorded']:.3f} {row['parallax_estimated']:.3f}"
        )
    fig = [row["figures"] for row in rows]
    med = lambda key: _nanmedian([getattr(f, key) for f in fig])  # noqa: E731
    print(
        f"egodex_bounds proj_offset_px={_nanmedian([r['bound'].offset_px for r in rows]):.1f} "
        f"proj_offset_pct={_nanmedian([100 * r['bound'].offset_px / r['width_px'] for r in rows]):.2f} "
        f"proj_scale={_nanmedian([r['bound'].scale for r in rows]):.3f} "
        f"tcp_a_pct={_nanmedian([100 * r['tcp_a_px'] / r['width_px'] for r in rows]):.2f} knuckle_depth_ratio={med('knuckle_depth_ratio'):.3f} "
        f"knuckle_cm={med('knuckle_cm'):.1f} parallax_frames={sum(r['parallax'] for r in rows)} "
        f"parallax_recorded_ratio={_nanmedian([r['parallax_recorded'] for r in rows]):.3f} "
        f"parallax_estimated_ratio={_nanmedian([r['parallax_estimated'] for r in rows]):.3f}"
    )
    print(
        f"egodex_truth tracked_in_view={med('tracked_in_view'):.3f} swaps={sum(f.swaps for f in fig)} "
        f"depth_ratio_median={med('depth_ratio'):.3f} wrist_cm_median={med('wrist_cm'):.1f} "
        f"tcp_cm_median={_nanmedian([r['tcp_cm'] for r in rows]):.1f} "
        f"width_cm_median={_nanmedian([r['width_cm'] for r in rows]):.1f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", type=Path, default=DEFAULT_FOLDER)
    parser.add_argument("--max-side-px", type=int, default=640)
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--keep", type=Path, help="run in this folder and keep it")
    parser.add_argument("--workdir", type=Path, help="measure a kept run (no workflow run)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="params.yaml override")
    parser.add_argument("--sheet", type=Path, help="write a contact sheet per episode into this folder")
    args = parser.parse_args()
    if not args.folder.is_dir():
        raise SystemExit(f"{args.folder}: no such folder (EgoDex episodes: <task>/<N>.hdf5 + <N>.mp4)")
    if args.workdir:
        repo = args.workdir / "repo"
        episodes = sorted(p.name for p in (repo / "data" / "hands" / PATH_B).iterdir())
    else:
        work = args.keep or Path(tempfile.mkdtemp(prefix="egodex_truth_"))
        work.mkdir(parents=True, exist_ok=True)
        repo, episodes = prepare(work, args.folder, args.max_side_px, workspace.parse_overrides(args.set))
        print(
            f"# {len(episodes)} episodes from {args.folder}, working size {args.max_side_px} px, run in {repo}",
            flush=True,
        )
        run_rules(repo, episodes, args.cores)
    params = yaml.safe_load((repo / "params.yaml").read_text())
    rows = [row for name in episodes for row in measure_episode(repo, name, params)]
    if args.sheet:
        for name in episodes:
            print(f"# contact sheet: {contact_sheet(repo, name, args.sheet)}")
    report(rows)


if __name__ == "__main__":
    main()
