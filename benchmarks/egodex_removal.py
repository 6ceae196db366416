"""Person removal judged against EgoDex's mocap arm skeleton (docs/visual.md, "Removal judged
against EgoDex's mocap").

For every EgoDex episode under FOLDER (default ``../shared/data/egodex``), a copy of the
repository (``ego2robot.evaluation.workspace.copy_repo``, the shipped ``params.yaml`` with ``--set``
overrides, ``robots.use`` = ``--robots``) runs the workflow's ``visual`` and ``render``
targets on an ``egodex`` source over the folder. Then, per episode, from the files the
workflow wrote (``rgb.mp4``, ``masks.npz``, ``inpaint.npz``, the composite of the first
morphology) and the recorded skeleton the segmenter draws but is not judged by here
(``hands.parquet``, ``arms.npz``), with :mod:`ego2robot.evaluation.removal_truth` (its
docstring defines the figures, radii and thresholds):

- ``recall``: arm-bone samples inside the mask (per side; the episode's figure is its
  worse side);
- ``precision``: median over frames of the mask's share near the recorded bones;
- ``arm_left``: bone samples whose inpainted colour is the original's;
- ``object_kept``: pixels near the grip point, outside the hand and forearm, that the fill
  leaves, over the frames where the hand is closed (Path A's gripper opening at or below its
  episode median: the hand holds or pushes something);
- ``person``: MediaPipe's person pixels after removal over before (``real_visual.py``'s
  ``person_ratio``), summed over the episode;
- ``calibrated``: the share of frames whose recorded hands were calibrated to the
  landmarker's joints found in that frame (the others the map of the fitted frames
  nearest in time), and the median scale of the map.

A contact sheet per episode (``--sheet DIR``, default ``benchmarks/out/egodex_removal/``):
frames at ¼, ½ and ¾, columns original (calibrated skeleton drawn) / mask / inpainted /
composite. The last line (medians over episodes; ``arm_recall_min`` the smallest):

    egodex_removal arm_recall_min= precision_median= arm_left_median= object_kept_median= person_ratio_median=

    python benchmarks/egodex_removal.py [FOLDER] [--robots panda] [--cores 2] [--keep DIR]
        [--workdir DIR] [--set KEY=VALUE ...] [--sheet DIR]
"""

from __future__ import annotations

import argparse
import tempfile
from functools import partial
from pathlib import Path

import cv2
import numpy as np
import yaml

from ego2robot import config
from ego2robot.evaluation import removal_truth as rt
from ego2robot.evaluation import workspace
from ego2robot.evaluation.landmarks import landmarker_joints
from ego2robot.evaluation.residuals import PersonResidual
from ego2robot.evaluation.sheets import overlay, tile
from ego2robot.geometry.camera import project
from ego2robot.io import episode as episode_io
from ego2robot.io import tables, video
from ego2robot.io import visual as visual_io
from ego2robot.visual.masks.hand_calibration import (
    fill_missing_maps,
    recorded_centroids,
    similarity_map,
    translation_map,
)
from ego2robot.visual.masks.skeleton import BONES
from ego2robot.visual.person_prior import MASKS_MODEL, PersonPrior, person_pixels

SOURCE = "egodex"
DEFAULT_FOLDER = workspace.SHARED_DATA / "egodex"
DEFAULT_OUT = config.REPO_ROOT / "benchmarks" / "out" / "egodex_removal"


def prepare(work: Path, folder: Path, robots: list[str], overrides: dict) -> Path:
    repo = workspace.copy_repo(work / "repo", shipped=True)
    workspace.set_params(
        repo,
        {
            "sources": {"synthetic": {"enabled": False}, SOURCE: {"enabled": True, "path": str(folder)}},
            "robots": {"use": robots},
        },
    )
    if overrides:
        workspace.set_params(repo, overrides)
    return repo


def run_workflow(repo: Path, cores: int) -> None:
    workspace.run_snakemake(repo, ["visual", "render"], cores, "egodex_removal_snakemake.log", tail_lines=30)


def run_in_process(work: Path, folder: Path, params: dict) -> list[str]:
    """The files :func:`measure_episode` reads (no composite), under ``work/data/``, from the
    stage functions the workflow's rules call — ingest, the action stage (for the grasp
    frames), masks, inpaint — without Snakemake: for the tests. The episode ids."""
    from ego2robot.action import stage as action_stage
    from ego2robot.hands import make_estimator
    from ego2robot.sources import egodex
    from ego2robot.visual.masks import stage as masks_stage
    from ego2robot.visual.removal import stage as inpaint_stage

    names = sorted(egodex.episode_files({"path": str(folder)}))
    for name in names:
        episode_dir = work / "data" / "episodes" / SOURCE / name
        egodex.ingest(
            {"path": str(folder), "max_side_px": params["sources"][SOURCE]["max_side_px"]}, SOURCE, name, episode_dir
        )
        action = work / "data" / "action" / SOURCE / name
        action.mkdir(parents=True, exist_ok=True)
        action_stage.run(episode_dir, action / "gripper.parquet", params["action"])
        visual = work / "data" / "visual" / SOURCE / name
        visual.mkdir(parents=True, exist_ok=True)
        landmarker = {"estimator": "builtin", "settings": {"builtin": params["hands"]["settings"]["builtin"]}}
        masks_stage.run_masks(episode_dir, visual / "masks.npz", params["masks"], partial(make_estimator, landmarker))
        inpaint_stage.run_inpaint(episode_dir, visual / "masks.npz", visual / "inpaint.npz", params["inpaint"], None)
    return names


def calibrations(
    meta: episode_io.EpisodeMeta, episode_dir: Path, hands: dict[str, dict[str, np.ndarray]], params: dict
) -> tuple[dict[str, list[np.ndarray]], float]:
    """Per side, the pixel map of each frame (module docstring of removal_truth) and the
    share of (side, frame) pairs calibrated from their own frame."""
    K = np.asarray(meta.K)
    truth = {side: np.where(arr["valid"][:, None, None], arr["keypoints"], np.nan) for side, arr in hands.items()}
    joints = landmarker_joints(meta, episode_dir, truth, params["hands"])
    maps: dict[str, list[np.ndarray]] = {}
    own = total = 0
    for side, recorded in truth.items():
        per_frame: list[np.ndarray | None] = []
        for t in range(meta.num_frames):
            if np.isfinite(joints[side][t]).all() and np.isfinite(recorded[t]).all() and (recorded[t][:, 2] > 0).all():
                per_frame.append(similarity_map(project(recorded[t], K), joints[side][t]))
            else:
                per_frame.append(None)
        own += sum(A is not None for A in per_frame)
        total += sum(np.isfinite(recorded).all(axis=(1, 2)))
        maps[side] = list(fill_missing_maps(per_frame, recorded_centroids(recorded, K)))
    return maps, own / max(total, 1)


def grasp_frames(gripper_file: Path, side: str, num_frames: int) -> np.ndarray:
    """(T,) the frames where Path A's gripper of ``side`` is at or below its median opening."""
    out = np.zeros(num_frames, bool)
    if not gripper_file.is_file():
        return out
    arrays = tables.gripper_arrays(tables.read_table(gripper_file, tables.GRIPPER_SCHEMA), side)
    if not len(arrays["frame"]):
        return out
    width = np.where(arrays["detected"], arrays["width"], np.nan)
    if np.isfinite(width).any():
        out[arrays["frame"]] = width <= np.nanmedian(width)
    return out


def measure_episode(repo: Path, name: str, params: dict, morphology: str, sheet: Path | None) -> dict:
    episode_dir = repo / "data" / "episodes" / SOURCE / name
    visual = repo / "data" / "visual" / SOURCE / name
    meta = episode_io.read_meta(episode_dir)
    K = np.asarray(meta.K)
    table = tables.read_table(episode_dir / "hands.parquet", tables.HANDS_SCHEMA)
    hands = {side: tables.hand_arrays(table, side, meta.num_frames) for side in meta.hands}
    arms = episode_io.read_arm_joints(episode_dir, meta.num_frames)
    masks = visual_io.open_masks(visual / "masks.npz")
    inpaint = visual_io.read_inpainted(visual / "inpaint.npz")
    maps, calibrated = calibrations(meta, episode_dir, hands, params)
    grasping = {
        side: grasp_frames(repo / "data" / "action" / SOURCE / name / "gripper.parquet", side, meta.num_frames)
        for side in hands
    }
    composite_file = repo / "data" / "robot" / SOURCE / name / morphology / "composite.mp4"
    composite = video.iter_frames(composite_file) if composite_file.is_file() else None
    totals = {side: rt.FrameFigures() for side in hands}
    precision, person = [], PersonResidual()
    picks = {int(meta.num_frames * q) for q in (0.25, 0.5, 0.75)}
    rows = []
    with PersonPrior(MASKS_MODEL) as prior:
        for t, frame in enumerate(video.iter_frames(episode_dir / "rgb.mp4")):
            filled = inpaint.apply(t, frame)
            composed = next(composite, None) if composite is not None else None
            mask, region = masks[t], inpaint.region_masks[t]
            drawn = {}
            for side, arrays in hands.items():
                if not arrays["valid"][t]:
                    continue
                hand_cam = arrays["keypoints"][t]
                A = maps[side][t]
                drawn[side] = (
                    hand_cam,
                    arms[side][t] if side in arms else None,
                    A @ K,
                    translation_map(A, project(hand_cam[0], K)) @ K,
                )
            near = rt.arm_region(mask.shape, list(drawn.values()))
            background = rt.ring_background(frame, region) if region.any() else None
            for side, (hand_cam, arm_cam, K_hand, K_arm) in drawn.items():
                counts = rt.side_figures(
                    frame,
                    filled,
                    mask,
                    region,
                    hand_cam,
                    arm_cam,
                    K_hand,
                    K_arm,
                    bool(grasping[side][t]),
                    near,
                    background,
                )
                total = totals[side]
                for key in vars(counts):
                    setattr(total, key, getattr(total, key) + getattr(counts, key))
            if mask.any() and drawn:
                precision.append(float((mask & near).sum() / mask.sum()))
            person.add(person_pixels(prior(frame)), person_pixels(prior(filled)))
            if t in picks:
                rows.append(
                    _sheet_row(frame, mask, filled, composed, list(drawn.values()), f"{name} t={t}", morphology)
                )
    if sheet is not None and rows:
        sheet.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(sheet / f"{name}.png"), cv2.cvtColor(np.vstack(rows), cv2.COLOR_RGB2BGR))
    recall = {side: c.covered / c.samples for side, c in totals.items() if c.samples}
    samples = sum(c.bone_samples for c in totals.values())
    grip = sum(c.grip_pixels for c in totals.values())
    return {
        "episode": name,
        "recall": min(recall.values()) if recall else float("nan"),
        "recall_sides": recall,
        "precision": float(np.median(precision)) if precision else float("nan"),
        "arm_left": sum(c.same_colour for c in totals.values()) / samples if samples else float("nan"),
        "arm_left_plain": sum(c.same_colour_plain for c in totals.values()) / samples if samples else float("nan"),
        "object_kept": sum(c.grip_kept for c in totals.values()) / grip if grip else float("nan"),
        "person": person.ratio,
        "calibrated": calibrated,
        "scale": float(np.median([A[0, 0] for side in maps for A in maps[side]])),
        "mask_area": float(np.median([masks[t].mean() for t in range(meta.num_frames)])),
    }


def _sheet_row(frame, mask, filled, composed, drawn, label, morphology) -> np.ndarray:
    skeleton = frame.copy()
    for hand_cam, arm_cam, K_hand, K_arm in drawn:
        uv = project(hand_cam, K_hand)
        for a, b in BONES:
            if np.isfinite(uv[[a, b]]).all():
                cv2.line(skeleton, tuple(np.int32(uv[a])), tuple(np.int32(uv[b])), (0, 255, 0), 1, cv2.LINE_AA)
        if arm_cam is not None:
            for a, b in rt.ARM_BONES:
                clipped = rt.clip_to_near_plane(arm_cam[a], arm_cam[b], rt.ARM_NEAR_PLANE_M)
                if clipped is not None:
                    p, q = project(np.stack(clipped), K_arm)
                    if np.isfinite([*p, *q]).all() and np.abs([*p, *q]).max() < 1e5:
                        cv2.line(skeleton, tuple(np.int32(p)), tuple(np.int32(q)), (255, 255, 0), 2, cv2.LINE_AA)
    composite = composed if composed is not None else np.zeros_like(frame)
    return np.hstack(
        [
            tile(skeleton, label),
            tile(overlay(frame, mask), "mask"),
            tile(filled, "inpainted"),
            tile(composite, morphology if composed is not None else "no composite"),
        ]
    )


def report(results: list[dict]) -> None:
    print("episode recall(left,right) precision arm_left(plain) object_kept person calibrated scale mask_area")
    for r in results:
        sides = ",".join(f"{s}:{v:.3f}" for s, v in sorted(r["recall_sides"].items()))
        print(
            f"{r['episode']} {r['recall']:.3f}({sides}) {r['precision']:.3f} {r['arm_left']:.3f}({r['arm_left_plain']:.3f}) {r['object_kept']:.3f} "
            f"{r['person']:.3f} {r['calibrated']:.2f} {r['scale']:.2f} {r['mask_area']:.3f}"
        )
    med = lambda key: float(np.nanmedian([r[key] for r in results])) if results else float("nan")  # noqa: E731
    print(
        f"egodex_removal arm_recall_min={min((r['recall'] for r in results), default=float('nan')):.3f} "
        f"precision_median={med('precision'):.3f} arm_left_median={med('arm_left'):.3f} "
        f"object_kept_median={med('object_kept'):.3f} person_ratio_median={med('person'):.3f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", type=Path, default=DEFAULT_FOLDER)
    parser.add_argument("--robots", nargs="+", default=["panda"])
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--keep", type=Path)
    parser.add_argument("--workdir", type=Path, help="measure a kept run (no workflow run)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--sheet", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args()
    if not args.folder.is_dir():
        raise SystemExit(f"{args.folder}: no such folder (EgoDex episodes: <task>/<N>.hdf5 + <N>.mp4)")
    if args.workdir:
        repo = args.workdir / "repo"
    else:
        work = args.keep or Path(tempfile.mkdtemp(prefix="egodex_removal_"))
        work.mkdir(parents=True, exist_ok=True)
        repo = prepare(work, args.folder, args.robots, workspace.parse_overrides(args.set))
        print(f"# run in {repo}", flush=True)
        run_workflow(repo, args.cores)
    params = yaml.safe_load((repo / "params.yaml").read_text())
    morphology = config.morphologies(params)[0]
    names = sorted(p.name for p in (repo / "data" / "visual" / SOURCE).iterdir() if (p / "inpaint.npz").is_file())
    results = [measure_episode(repo, name, params, morphology, args.sheet) for name in names]
    print(f"# contact sheets: {args.sheet}/<episode>.png")
    report(results)


if __name__ == "__main__":
    main()
