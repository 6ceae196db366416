"""Arm masks and hand removal against the synthetic ground truth, side by side with baselines.

For each synthetic episode (generated as ``params.yaml`` ships the source, and encoded to
H.264 like the pipeline's own ``rgb.mp4``):

- masks: the built-in segmenter + App. A.4 post-processing; IoU against ``gt`` per frame
  with a visible arm; and ``objects kept``: over the frames where a hand carries an object
  (``gt/object_mask.npz``'s ``held``), the share of the objects' visible pixels the masks
  leave out (1 = the held object stays in the video for the robot's gripper to hold);
- inpaint: the built-in temporal inpainter against ``cv2.inpaint`` alone (Telea) on the same
  frames and the same fill regions; PSNR inside the GT arm mask against the clean plate.
  The inpainter is given the built-in masks (the pipeline as it runs) and, separately, the
  GT masks (the inpainter alone). Also printed: the share of GT-mask pixels that no frame
  ever showed (filled spatially by necessity) and the PSNR over the pixels some frame saw.
- bound: what copying from other frames can reach at best on this rig. Each GT-mask pixel is
  carried with the exact camera poses and GT depth into every other frame; it is visible
  there if it lands in the image, outside that frame's person, on that frame's visible
  surface. The oracle fill takes the clean plate on every visible pixel and ``cv2.inpaint``
  for the rest.

The last lines: ``masks iou_median=<x>``, ``objects kept_median=<x>`` (median over episodes)
and ``inpaint psnr_median=<x> baseline_psnr_median=<y>`` (pipeline masks).

    python benchmarks/visual.py [--episodes right-000 left-000 bimanual-000] [--stride 2]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from ego2robot import config
from ego2robot.evaluation.image_metrics import mask_iou, psnr
from ego2robot.geometry.camera import invert_transform, project, transform_points
from ego2robot.io import tables, video
from ego2robot.render.camera import pixel_rays
from ego2robot.sources import synthetic
from ego2robot.visual.masks.stage import segment_episode
from ego2robot.visual.removal.fill import inpaint_video
from ego2robot.visual.removal.spatial import inpaint_spatial

PARAMS = config.load_params()


def never_visible(ep: synthetic.SyntheticEpisode, t: int) -> np.ndarray:
    """(H, W) bool: GT person pixels of frame ``t`` whose background no other frame shows."""
    depth, person, K = ep.rendered.depth_clean, ep.rendered.arm_mask, np.asarray(ep.meta.K)
    T_world_cam = ep.animation.T_world_cam
    height, width = person.shape[1:]
    v, u = np.nonzero(person[t])
    rays = pixel_rays(K, T_world_cam[t], np.stack([u, v], axis=1).astype(float))
    distance = depth[t, v, u] / (rays @ T_world_cam[t][:3, 2])  # z-depth → distance along each ray
    world = T_world_cam[t][:3, 3] + rays * distance[:, None]
    visible = np.zeros(len(u), bool)
    for s in range(len(depth)):
        if s == t:
            continue
        cam = transform_points(invert_transform(T_world_cam[s]), world)
        with np.errstate(invalid="ignore"):  # behind the camera project() gives NaN: outside
            pix = np.round(np.nan_to_num(project(cam, K), nan=-1.0, posinf=-1.0, neginf=-1.0)).astype(int)
        inside = (pix[:, 0] >= 0) & (pix[:, 0] < width) & (pix[:, 1] >= 0) & (pix[:, 1] < height)
        idx = np.flatnonzero(inside)
        surface = depth[s, pix[idx, 1], pix[idx, 0]]
        unblocked = np.abs(cam[idx, 2] - surface) < np.maximum(0.005, 0.01 * surface)
        visible[idx[unblocked & ~person[s, pix[idx, 1], pix[idx, 0]]]] = True
    out = np.zeros_like(person[t])
    out[v[~visible], u[~visible]] = True
    return out


def evaluate(episode: str, stride: int, work: Path) -> dict[str, list[float]]:
    ep = synthetic.generate(PARAMS["sources"]["synthetic"], "synthetic", episode)
    folder = work / episode
    synthetic.write_episode(ep, folder)
    frames = video.read_frames(folder / "rgb.mp4")
    gt, plate = ep.rendered.arm_mask, ep.rendered.clean_plate
    table = tables.read_table(folder / "hands.parquet", tables.HANDS_SCHEMA)
    hands = {h: tables.hand_arrays(table, h, ep.meta.num_frames) for h in ep.meta.hands}
    start = time.perf_counter()
    masks = segment_episode(frames, hands, ep.meta.intrinsics, PARAMS["masks"])
    seconds_masks = (time.perf_counter() - start) / len(frames)
    settings = PARAMS["inpaint"]["settings"].get("builtin")
    start = time.perf_counter()
    ours = inpaint_video(frames, masks, settings)
    seconds_inpaint = (time.perf_counter() - start) / len(frames)
    oracle = inpaint_video(frames, gt, settings)
    keys = ("iou", "psnr", "baseline", "psnr_gt", "baseline_gt", "seen_gt", "bound", "never", "kept")
    out: dict[str, list[float]] = {k: [] for k in keys}
    held = synthetic.held_frames(ep.animation)
    objects = ep.rendered.object_mask[held]
    if objects.any():
        out["kept"].append(float(1.0 - (masks[held] & objects).sum() / objects.sum()))
    for t in range(0, len(frames), stride):
        if not gt[t].any():
            continue
        out["iou"].append(mask_iou(masks[t], gt[t]))
        out["psnr"].append(psnr(ours.frames[t], plate[t], gt[t]))
        out["baseline"].append(psnr(inpaint_spatial(frames[t], ours.regions[t]), plate[t], gt[t]))
        out["psnr_gt"].append(psnr(oracle.frames[t], plate[t], gt[t]))
        out["baseline_gt"].append(psnr(inpaint_spatial(frames[t], oracle.regions[t]), plate[t], gt[t]))
        seen = gt[t] & ~oracle.unseen[t]
        if seen.sum() >= 50:
            out["seen_gt"].append(psnr(oracle.frames[t], plate[t], seen))
        never = never_visible(ep, t)
        copied = np.where(gt[t][..., None] & ~never[..., None], plate[t], frames[t])
        out["bound"].append(psnr(inpaint_spatial(copied, never), plate[t], gt[t]))
        out["never"].append(float(never.sum() / gt[t].sum()))
    unseen = float((oracle.unseen & gt).sum() / max(gt.sum(), 1))
    kept = out["kept"][0] if out["kept"] else float("nan")
    print(
        f"{episode:<14} {np.median(out['iou']):>6.3f} {kept:>6.3f} {np.median(out['psnr']):>7.2f} {np.median(out['baseline']):>7.2f}"
        f" {np.median(out['psnr_gt']):>7.2f} {np.median(out['baseline_gt']):>7.2f} {np.median(out['seen_gt']):>7.2f}"
        f" {100 * unseen:>7.1f} {100 * np.mean(out['never']):>6.1f} {np.median(out['bound']):>6.2f}"
        f" {seconds_masks:>6.2f} {seconds_inpaint:>6.2f}"
    )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", nargs="+", default=["right-000", "right-001", "left-000", "bimanual-000"])
    parser.add_argument("--stride", type=int, default=2, help="evaluate every n-th frame")
    args = parser.parse_args()
    print(
        f"{'episode':<14} {'IoU':>6} {'kept':>6} {'PSNR':>7} {'cv2':>7} {'PSNRgt':>7} {'cv2gt':>7} {'seen':>7} {'unseen%':>7}"
        f" {'never%':>6} {'bound':>6} {'s/f m':>6} {'s/f i':>6}"
    )
    totals: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for episode in args.episodes:
            for key, values in evaluate(episode, args.stride, Path(tmp)).items():
                totals.setdefault(key, []).extend(values)
    print(
        f"all frames: PSNR with GT masks {np.median(totals['psnr_gt']):.2f} dB (cv2.inpaint {np.median(totals['baseline_gt']):.2f});"
        f" on pixels some frame saw {np.median(totals['seen_gt']):.2f} dB"
    )
    print(
        f"bound: {100 * np.mean(totals['never']):.1f} % of GT arm pixels are visible in no other frame (exact poses"
        f" and depth); copying every visible one exactly gives {np.median(totals['bound']):.2f} dB"
    )
    print(f"masks iou_median={np.median(totals['iou']):.3f}")
    print(f"objects kept_median={np.median(totals['kept']) if totals['kept'] else float('nan'):.3f}")
    print(
        f"inpaint psnr_median={np.median(totals['psnr']):.2f} baseline_psnr_median={np.median(totals['baseline']):.2f}"
    )


if __name__ == "__main__":
    main()
