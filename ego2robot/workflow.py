"""The thin layer between Snakemake rules and the stage functions.

A rule's ``script:`` calls :func:`run_job` with one of the ``*_episode`` functions below.
It routes logging to the rule's ``log:`` file, and turns an :class:`Ego2RobotError` into one
line (``ERROR <file or key>: <problem>``) in the log and on stderr plus a non-zero exit, so
that job fails, Snakemake's ``--keep-going`` carries on with the others, and atomic writes
guarantee nothing half-written stays behind.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from typing import Any

from ego2robot import sources
from ego2robot.errors import Ego2RobotError

log = logging.getLogger("ego2robot")


def run_job(smk: Any, function: Callable[[Any], None]) -> None:
    """Run ``function(smk)`` for a Snakemake job with logging and one-line errors."""
    handlers: list[logging.Handler] = [logging.StreamHandler(sys.stderr)]
    if smk.log:
        handlers.append(logging.FileHandler(str(smk.log[0]), mode="w"))
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s", handlers=handlers, force=True)
    try:
        function(smk)
    except Ego2RobotError as exc:
        log.error("%s", exc)
        raise SystemExit(1) from None


def ingest_episode(smk: Any) -> None:
    """Rule ``ingest_episode``: write ``data/episodes/{source}/{episode}``."""
    source, episode = smk.wildcards.source, smk.wildcards.episode
    cfg = smk.params.source
    log.info("ingest %s/%s with adapter %s", source, episode, cfg["adapter"])
    sources.adapter(cfg["adapter"], source).ingest(cfg, source, episode, smk.output[0])
    log.info("wrote %s", smk.output[0])


def action_episode(smk: Any) -> None:
    """Rule ``action_episode``: ``data/action/{source}/{episode}/gripper.parquet``."""
    from ego2robot.action import stage

    stage.run(smk.input.episode, smk.output.gripper, smk.params.action)
    log.info("wrote %s", smk.output.gripper)


def reach_map_job(smk: Any) -> None:
    """Rule ``reach_map``: ``data/reach/{morphology}/reach_map.npz``."""
    import time

    from ego2robot.base_search.reach_map import build_reach_map, save_reach_map
    from ego2robot.robots.registry import load_robot

    cfg = smk.params.reach_map
    start = time.perf_counter()
    robot = load_robot(smk.wildcards.morphology)
    reach_map = build_reach_map(robot, cfg["voxel_size_m"], cfg["orientation_bins"], cfg["roll_bins"],
                                cfg["joint_samples"], cfg["seed"])  # fmt: skip
    save_reach_map(reach_map, smk.output.reach_map)
    log.info("reach map %s: %s cells, %.1f %% reachable, %.1f s", smk.wildcards.morphology,
             reach_map.occupancy.shape, 100 * reach_map.occupancy.mean(), time.perf_counter() - start)  # fmt: skip


def base_job(smk: Any) -> None:
    """Rule ``base_episode``: ``data/robot/{source}/{episode}/{morphology}/base.json``."""
    from ego2robot.base_search import stage

    stage.run(smk.input.episode, smk.input.gripper, smk.input.reach_map, smk.wildcards.morphology,
              smk.output.base, smk.params.base_search, smk.params.ik)  # fmt: skip


def masks_job(smk: Any) -> None:
    """Rule ``masks_episode``: ``data/visual/{source}/{episode}/masks.npz``."""
    from ego2robot.visual import stage

    stage.run_masks(smk.input.episode, smk.output.masks, smk.params.masks)


def inpaint_job(smk: Any) -> None:
    """Rule ``inpaint_episode``: ``data/visual/{source}/{episode}/inpaint.npz``."""
    from ego2robot.visual import stage

    stage.run_inpaint(smk.input.episode, smk.input.masks, smk.output.inpaint, smk.params.inpaint)


def depth_job(smk: Any) -> None:
    """Rule ``depth_episode``: ``data/visual/{source}/{episode}/depth.npz``."""
    from ego2robot.visual import stage

    result = stage.run_depth(smk.input.episode, smk.input.gripper, smk.input.masks, smk.output.depth, smk.params.depth)
    log.info("scene depth: %s", result.kind)


def render_job(smk: Any) -> None:
    """Rule ``render_episode``: composite video, joints and L1 facts of one morphology."""
    from pathlib import Path

    from ego2robot.render import stage

    out_dir = Path(smk.output.video).parent
    params = {"ik": smk.params.ik, "render": smk.params.render, "composite": smk.params.composite}
    stage.render_episode(smk.input.episode, smk.input.gripper, smk.input.base, smk.input.masks, smk.input.inpaint,
                         smk.input.depth, smk.wildcards.morphology, out_dir, params)  # fmt: skip


def hands_job(smk: Any) -> None:
    """Rule ``hands_video``: ``data/hands/{source}/{video}`` (Path B)."""
    from ego2robot.hands import stage

    stage.run_hands(smk.wildcards.source, smk.wildcards.video, smk.params.source, smk.params.hands, smk.output.hands,
                    smk.params.masks)  # fmt: skip


def segment_job(smk: Any) -> None:
    """Checkpoint ``segment_video``: ``data/segments/{source}/{video}.json``."""
    from ego2robot.hands import stage

    segments = stage.run_segment(smk.input.hands, smk.output.segments, smk.params.segment, smk.params.vlm)
    log.info("%s/%s: %d episode(s)", smk.wildcards.source, smk.wildcards.video, len(segments))


def episode_from_segment_job(smk: Any) -> None:
    """Rule ``episode_from_segment``: ``data/episodes/{source}/{video}-{k}``."""
    from ego2robot.hands import stage

    episode = f"{smk.wildcards.video}-{smk.wildcards.k}"
    stage.cut_episode(smk.input.hands, smk.input.segments, episode, smk.output.episode)


def _dataset_items(smk: Any) -> list[tuple[str, str, str]]:
    """(episode dir, render dir, audit file) per episode of a per-dataset job."""
    from pathlib import Path

    return [(str(e), str(Path(f).parent), str(a)) for e, f, a in zip(smk.input.episodes, smk.input.frames, smk.input.audits)]


def audit_job(smk: Any) -> None:
    """Rule ``audit_episode``: ``data/curate/{source}/{morphology}/l3/{episode}.json``."""
    import json

    from ego2robot.curation import l3
    from ego2robot.io import episode as episode_io
    from ego2robot.io.atomic import write_text_atomic

    meta = episode_io.read_meta(smk.input.episode)
    record = l3.audit_video(smk.input.video, meta.instruction, meta.fps, meta.num_frames, smk.params.l3, smk.params.vlm)
    record.update(source=meta.source, episode=meta.episode, morphology=smk.wildcards.morphology)
    write_text_atomic(smk.output.audit, json.dumps(record, indent=1) + "\n")
    log.info("L3 %s/%s/%s: %s", meta.source, meta.episode, smk.wildcards.morphology, record["status"])


def curate_job(smk: Any) -> None:
    """Rule ``curate_dataset``: ``data/curate/{source}/{morphology}/`` frames + report."""
    from pathlib import Path

    from ego2robot.curation import stage

    title = f"{smk.wildcards.source} / {smk.wildcards.morphology}"
    stage.run_curation(_dataset_items(smk), Path(smk.output.frames).parent, smk.params.curation, title)


def export_job(smk: Any) -> None:
    """Rule ``export_dataset``: ``data/export/{source}/{morphology}`` (LeRobot v3.0)."""
    from pathlib import Path

    from ego2robot.export import stage

    stage.run_export(_dataset_items(smk), Path(smk.input.curated).parent, smk.output.dataset, smk.wildcards.source,
                     smk.wildcards.morphology, smk.params.source, smk.params.export)  # fmt: skip


def manifests_job(smk: Any) -> None:
    """Rule ``manifests``: ``data/manifests/<ratio>.json`` and ``.md``."""
    from pathlib import Path

    from ego2robot.export import stage

    infos = [str(Path(d) / "meta" / "info.json") for d in smk.input.datasets]
    stage.run_manifests(infos, Path(smk.output.manifests[0]).parent, smk.params.mix)


def report_job(smk: Any) -> None:
    """Rule ``report_dataset``: the report figures of one (source, morphology)."""
    from ego2robot.report import stage

    keys = ("episodes", "masks", "inpaint", "videos", "gripper", "base")
    items = [dict(zip(("episode", "masks", "inpaint", "composite", "gripper", "base"), row))
             for row in zip(*(smk.input[k] for k in keys))]  # fmt: skip
    stage.run_report(items, smk.input.report, {k: smk.output[k] for k in ("sheet", "trajectory", "base", "curation")})
