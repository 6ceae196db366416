"""Stage metrics for ``dvc metrics`` and ``dvc plots``: small JSON trees and CSV curves.

Each ``*_metrics`` function turns already-read stage outputs into a nested dict of numbers
keyed ``source → morphology → …`` (DVC flattens it to ``synthetic.arx_l5.episodes.kept``
in ``dvc metrics show`` / ``diff`` and ``dvc exp show``). :func:`write_stage_metrics` is the
I/O around them: it reads a stage's folder and writes ``metrics/<stage>.json`` (and the
stage's plots under ``metrics/plots/``). Only stages whose numbers answer "what did this
change do" have metrics: ingest (episodes, frames, hours), visual (mask IoU and inpainting
PSNR against ground truth, sources with ``gt/`` only), robot (base-search feasibility),
curate (yield per level and reason, kept episodes as a function of the L2 threshold) and
export (episodes, frames and hours exported).
"""

from __future__ import annotations

import csv
import io
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ego2robot.io.atomic import write_text_atomic

METRICS_DIR = Path("metrics")
# The L2 episode threshold of the kept-vs-threshold curve (curation.l2.max_invalid_ratio).
THRESHOLD_GRID = tuple(round(0.05 * i, 2) for i in range(21))


def _round(x: float, digits: int = 4) -> float:
    return float(round(float(x), digits))


def ingest_metrics(episodes: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    """Per source, from its ``episode.json`` dicts: episodes, frames and hours ingested."""
    out = {}
    for source, metas in sorted(episodes.items()):
        frames = sum(m["num_frames"] for m in metas)
        seconds = sum(m["num_frames"] / m["fps"] for m in metas)
        out[source] = {"episodes": len(metas), "frames": frames, "hours": _round(seconds / 3600.0, 6)}
    return out


def visual_metrics(per_episode: dict[str, dict[str, list[float]]]) -> dict[str, Any]:
    """Per source: median over frames (with a visible GT arm) of mask IoU and of the
    inpainting PSNR inside the GT mask against the clean plate; ``per_episode`` maps
    ``source/episode`` to its per-frame ``iou`` and ``psnr`` lists."""
    pooled: dict[str, dict[str, list[float]]] = defaultdict(lambda: {"iou": [], "psnr": []})
    for key, values in per_episode.items():
        source = key.split("/")[0]
        for name in ("iou", "psnr"):
            pooled[source][name] += [v for v in values[name] if np.isfinite(v)]
    return {
        source: {
            "episodes": sum(k.split("/")[0] == source for k in per_episode),
            "frames": len(v["iou"]),
            "mask_iou_median": _round(np.median(v["iou"])) if v["iou"] else None,
            "inpaint_psnr_median": _round(np.median(v["psnr"]), 2) if v["psnr"] else None,
        }
        for source, v in sorted(pooled.items())
    }


def robot_metrics(bases: list[dict[str, Any]]) -> dict[str, Any]:
    """Per source and morphology, from ``base.json`` dicts: how many episodes have a
    feasible base (every arm with FR > 0) and the mean feasibility rate of their arms."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for base in bases:
        groups[(base["source"], base["morphology"])].append(base)
    out: dict[str, Any] = defaultdict(dict)
    for (source, morphology), items in sorted(groups.items()):
        frs = [arm.get("fr", 0.0) for b in items for arm in b.get("arms", {}).values()]
        feasible = sum(bool(b.get("feasible")) for b in items)
        out[source][morphology] = {
            "episodes": len(items),
            "feasible": feasible,
            "feasible_share": _round(feasible / len(items)),
            "arm_fr_mean": _round(np.mean(frs)) if frs else 0.0,
        }
    return dict(out)


def curate_metrics(reports: dict[tuple[str, str], dict[str, Any]]) -> dict[str, Any]:
    """Per source and morphology, from curation ``report.json`` dicts: episodes and frames
    kept and removed, by level and by reason."""
    out: dict[str, Any] = defaultdict(dict)
    for (source, morphology), rep in sorted(reports.items()):
        ep, fr = rep["episodes"], rep["frames"]
        out[source][morphology] = {
            "episodes": {"total": ep["total"], "kept": ep["kept"], "removed_by_reason": ep["removed_by_reason"]},
            "frames": {
                "total": fr["total"],
                "kept": fr["kept"],
                "removed_by_level": fr["removed_by_level"],
                "by_reason": fr["by_reason"],
            },
            "yield": {
                "episodes": _round(ep["kept"] / ep["total"]) if ep["total"] else 0.0,
                "frames": _round(fr["kept"] / fr["total"]) if fr["total"] else 0.0,
            },
        }
    return dict(out)


def kept_vs_threshold(
    reports: dict[tuple[str, str], dict[str, Any]], grid: tuple[float, ...] = THRESHOLD_GRID
) -> list[dict[str, Any]]:
    """The curve "episodes and frames kept if ``curation.l2.max_invalid_ratio`` were x",
    over every dataset: an episode is kept at x when its invalid-frame ratio is ≤ x and no
    reason other than the ratio removed it (the other reasons do not depend on x)."""
    rows = []
    episodes = [e for rep in reports.values() for e in rep["per_episode"].values()]
    for x in grid:
        kept = [e for e in episodes if e["invalid_ratio"] <= x and not set(e["reasons"]) - {"invalid_ratio"}]
        rows.append(
            {"max_invalid_ratio": x, "kept_episodes": len(kept), "kept_frames": sum(e["valid_frames"] for e in kept)}
        )
    return rows


def export_metrics(infos: dict[tuple[str, str], dict[str, Any]]) -> dict[str, Any]:
    """Per source and morphology, from LeRobot ``meta/info.json`` dicts: exported episodes,
    frames and hours."""
    out: dict[str, Any] = defaultdict(dict)
    for (source, morphology), info in sorted(infos.items()):
        fps = float(info.get("fps") or 0.0)
        frames = int(info["total_frames"])
        out[source][morphology] = {
            "episodes": int(info["total_episodes"]),
            "frames": frames,
            "hours": _round(frames / fps / 3600.0, 6) if fps else 0.0,
        }
    return dict(out)


# -- I/O: read a stage's folder, write its metrics ------------------------------------------


def _json(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text())


def _episode_visual_quality(folder: Path, visual: Path) -> dict[str, list[float]]:
    from ego2robot.evaluation.image_metrics import mask_iou, psnr
    from ego2robot.io import video
    from ego2robot.io.visual import open_masks, read_inpainted
    from ego2robot.sources.synthetic import read_ground_truth

    gt = read_ground_truth(folder)
    masks, fill = open_masks(visual / "masks.npz"), read_inpainted(visual / "inpaint.npz")
    out: dict[str, list[float]] = {"iou": [], "psnr": []}
    for t, frame in enumerate(video.iter_frames(folder / "rgb.mp4")):
        truth = gt["arm_mask"][t]
        if not truth.any():
            continue
        out["iou"].append(mask_iou(masks[t], truth))
        out["psnr"].append(psnr(fill.apply(t, frame), gt["clean_plate"][t], truth))
    return out


def collect(stage: str, root: Path) -> tuple[dict[str, Any] | None, dict[str, list[dict[str, Any]]]]:
    """A stage's metrics tree and plots (``{name: rows}``) from its outputs under ``root``."""
    data = root / "data"
    if stage == "ingest":
        metas: dict[str, list[dict[str, Any]]] = defaultdict(list)
        for path in sorted(data.glob("episodes/*/*/episode.json")):
            metas[path.parent.parent.name].append(_json(path))
        return ingest_metrics(metas), {}
    if stage == "visual":
        quality = {}
        for path in sorted(data.glob("episodes/*/*/episode.json")):
            visual = data / "visual" / path.parent.parent.name / path.parent.name
            if _json(path).get("has_ground_truth") and (visual / "inpaint.npz").is_file():
                quality[f"{path.parent.parent.name}/{path.parent.name}"] = _episode_visual_quality(path.parent, visual)
        return visual_metrics(quality), {}
    if stage == "robot":
        return robot_metrics([_json(p) for p in sorted(data.glob("robot/*/*/*/base.json"))]), {}
    if stage == "curate":
        reports = {(p.parent.parent.name, p.parent.name): _json(p) for p in sorted(data.glob("curate/*/*/report.json"))}
        return curate_metrics(reports), {"curate_kept_vs_max_invalid_ratio": kept_vs_threshold(reports)}
    if stage == "export":
        infos = {
            (p.parent.parent.parent.name, p.parent.parent.name): _json(p)
            for p in sorted(data.glob("export/*/*/meta/info.json"))
        }
        return export_metrics(infos), {}
    return None, {}


def _csv(rows: list[dict[str, Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]) if rows else [], lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def write_stage_metrics(stage: str, root: str | Path = ".") -> list[Path]:
    """Write ``metrics/<stage>.json`` and its plots' CSVs; the files written."""
    root = Path(root)
    tree, plots = collect(stage, root)
    written = []
    if tree is not None:
        target = root / METRICS_DIR / f"{stage}.json"
        write_text_atomic(target, json.dumps(tree, indent=1, sort_keys=True) + "\n")
        written.append(target)
    for name, rows in plots.items():
        target = root / METRICS_DIR / "plots" / f"{name}.csv"
        write_text_atomic(target, _csv(rows))
        written.append(target)
    return written
