"""Rule ``report_dataset``: the report figures of one (source, morphology) from what the
pipeline wrote (episode folders, visual outputs, gripper trajectories, bases, curation)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ego2robot.io import episode as episode_io
from ego2robot.io import tables, video
from ego2robot.io import visual as visual_io
from ego2robot.report import figures

SHEET_ROWS = 4  # frames sampled for the contact sheet


def run_report(items: list[dict[str, str]], curate_report: str | Path, out: dict[str, str]) -> None:
    """``items``: per episode its ``episode`` folder, ``masks``, ``inpaint``, ``composite``,
    ``gripper`` and ``base`` files; ``out``: ``sheet``, ``trajectory``, ``base``, ``curation`` PNGs."""
    tracks: dict[str, dict[str, dict[str, np.ndarray]]] = {}
    fps: dict[str, float] = {}
    bases: dict[str, dict[str, Any]] = {}
    for item in items:
        meta = episode_io.read_meta(item["episode"])
        fps[meta.episode] = meta.fps
        table = tables.read_table(item["gripper"], tables.GRIPPER_SCHEMA)
        tracks[meta.episode] = {}
        for hand in meta.hands:
            arrays = tables.gripper_arrays(table, hand)
            position = np.where(arrays["valid"][:, None], arrays["position"], np.nan)
            tracks[meta.episode][hand] = {
                "position": position,
                "width": np.where(arrays["valid"], arrays["width"], np.nan),
            }
        bases[meta.episode] = json.loads(Path(item["base"]).read_text())
    figures.save_png(out["curation"], figures.curation_figure(json.loads(Path(curate_report).read_text())))
    if not items:  # a source that yielded no episode (e.g. no hand in any video)
        for key in ("sheet", "trajectory", "base"):
            figures.save_png(out[key], figures.notice("no episode in this dataset"))
        return
    first = items[0]
    meta = episode_io.read_meta(first["episode"])
    picks = np.unique(np.linspace(0, meta.num_frames - 1, SHEET_ROWS).round().astype(int)).tolist()
    # Only the sampled frames are decoded (an episode's whole video need not fit in memory).
    source = list(video.iter_frames_at(Path(first["episode"]) / "rgb.mp4", picks))
    composite = list(video.iter_frames_at(first["composite"], picks))
    masks = visual_io.open_masks(first["masks"])
    inpainted = visual_io.read_inpainted(first["inpaint"])
    sheet = figures.contact_sheet(
        source, [masks[t] for t in picks], [inpainted.apply(t, f) for t, f in zip(picks, source)], composite, picks
    )
    figures.save_png(out["sheet"], sheet)
    figures.save_png(out["trajectory"], figures.trajectory_figure(tracks, fps))
    figures.save_png(out["base"], figures.base_figure(bases, tracks))
