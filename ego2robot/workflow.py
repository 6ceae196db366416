"""The thin layer between Snakemake rules and the stage functions.

A rule's ``script:`` calls :func:`run_job` with one of the ``*_episode`` functions below.
It routes logging to the rule's ``log:`` file, and turns an :class:`Ego2RobotError` into one
line (``ERROR <file or key>: <problem>``) in the log and on stderr plus a non-zero exit, so
that job fails, Snakemake's ``--keep-going`` carries on with the others, and atomic writes
guarantee nothing half-written stays behind.

A rule's jobs are one per episode, or one per shard of episodes (``workflow.episodes_per_job``
in params.yaml). A shard job carries ``params.unit`` (its episode ids and the per-episode
file patterns); :func:`run_job` then runs the same step once per episode on an
:class:`EpisodeJob` view shaped like Snakemake's job object, and writes the shard's marker
last. A per-dataset job in shard mode carries ``params.dataset_unit`` instead, from which
the view's per-episode input lists are rebuilt. The step functions never know which it was.
"""

from __future__ import annotations

import hashlib
import json
import logging
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ego2robot.errors import Ego2RobotError
from ego2robot.io.atomic import remove_stale_temporaries, write_text_atomic

log = logging.getLogger("ego2robot")


def shard_episodes(episodes: list[str], episodes_per_job: int) -> dict[str, list[str]]:
    """Consecutive shards of ``episodes_per_job`` episodes: ``shard-00000`` → its ids.

    Shards follow the listing's order, so appending episodes to a source changes only its
    last shard and adds new ones (an episode inserted earlier moves every later shard)."""
    if episodes_per_job < 1:
        raise ValueError(f"episodes_per_job must be >= 1, got {episodes_per_job}")
    return {
        f"shard-{i // episodes_per_job:05d}": episodes[i : i + episodes_per_job]
        for i in range(0, len(episodes), episodes_per_job)
    }


def adjacent_episodes(segments: list[dict[str, Any]], episode: str, reach: int) -> dict[str, list[str]]:
    """The episodes cut from the same video just before and just after ``episode``
    (``segments``: a segment checkpoint's list, each with ``episode``, ``start_frame`` and
    ``end_frame``), nearest first: ``{"before": [...], "after": [...]}``.

    A side goes on while the next episode out starts exactly where the last one ends (a gap
    or an overlap stops it) and until the episodes taken hold ``reach`` frames. Path B's
    inpaint job copies from their frames too: the background an arm hides near the start or
    the end of an episode often shows just outside it."""
    ordered = sorted(segments, key=lambda s: (int(s["start_frame"]), int(s["end_frame"])))
    index = next((i for i, s in enumerate(ordered) if s["episode"] == episode), None)
    out: dict[str, list[str]] = {"before": [], "after": []}
    if index is None or reach <= 0:
        return out
    for side, step in (("before", -1), ("after", 1)):
        edge = int(ordered[index]["start_frame" if step < 0 else "end_frame"])
        held, j = 0, index + step
        while held < reach and 0 <= j < len(ordered):
            segment = ordered[j]
            if int(segment["end_frame" if step < 0 else "start_frame"]) != edge:
                break
            out[side].append(segment["episode"])
            held += int(segment["end_frame"]) - int(segment["start_frame"])
            edge = int(segment["start_frame" if step < 0 else "end_frame"])
            j += step
    return out


class Names(dict):
    """A dict read by attribute too, like Snakemake's named lists (``job.input.episode``)."""

    def __getattr__(self, name: str) -> Any:
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None


@dataclass
class EpisodeJob:
    """One episode's share of a shard job: what a step function reads of a Snakemake job."""

    input: Names
    output: Names
    wildcards: Names
    params: Any
    log: list[str]


def _named(items: Any) -> dict[str, Any]:
    return {name: items[name] for name in items.keys()}  # noqa: SIM118 (a Snakemake Namedlist iterates its values)


def episode_jobs(smk: Any) -> list[EpisodeJob]:
    """The per-episode views of a shard job (its ``params.unit``): inputs and outputs are
    the unit's patterns formatted for each episode, other inputs pass through."""
    unit = smk.params.unit
    source, morphology = smk.wildcards.source, getattr(smk.wildcards, "morphology", None)
    others = {k: v for k, v in _named(smk.input).items() if k not in unit["inputs"]}
    jobs = []
    for episode in unit["episodes"]:
        names = {"source": source, "episode": episode, "morphology": morphology}
        jobs.append(
            EpisodeJob(
                input=Names(others, **{k: p.format(**names) for k, p in unit["inputs"].items()}),
                output=Names({k: p.format(**names) for k, p in unit["outputs"].items()}),
                wildcards=Names({k: v for k, v in names.items() if v is not None}),
                params=smk.params,
                log=list(smk.log),
            )
        )
    return jobs


def dataset_job(smk: Any) -> EpisodeJob:
    """A per-dataset job in shard mode (``params.dataset_unit``): its per-episode input
    lists rebuilt from the patterns and the source's episode ids."""
    unit = smk.params.dataset_unit
    names = {"source": smk.wildcards.source, "morphology": smk.wildcards.morphology}
    inputs = {k: v for k, v in _named(smk.input).items() if k != "shards"}
    for key, pattern in unit["patterns"].items():
        inputs[key] = [pattern.format(episode=e, **names) for e in unit["episodes"]]
    return EpisodeJob(Names(inputs), Names(_named(smk.output)), Names(_named(smk.wildcards)), smk.params, list(smk.log))


def write_shard_marker(marker: str | Path, jobs: list[EpisodeJob]) -> None:
    """The shard's marker, written last: its episodes and the SHA-256 of every file they
    wrote, so a rerun that changes any of them changes the marker's bytes too (Snakemake
    compares checksums of small files before it reruns what depends on them)."""
    files = {}
    for job in jobs:
        for path in job.output.values():
            target = Path(path)
            for file in sorted(target.rglob("*")) if target.is_dir() else [target]:
                if file.is_file():
                    files[str(file)] = hashlib.sha256(file.read_bytes()).hexdigest()
    record = {"episodes": [job.wildcards.episode for job in jobs], "files": files}
    write_text_atomic(marker, json.dumps(record, indent=1) + "\n")


def _remove_stale(outputs: list[str]) -> None:
    """A killed earlier run of this job may have left temporaries beside its outputs."""
    for path in outputs:
        for stale in remove_stale_temporaries(path):
            log.info("removed %s, left by an interrupted run", stale)


def run_job(smk: Any, function: Callable[[Any], None]) -> None:
    """Run ``function`` for a Snakemake job with logging and one-line errors: once on the
    job itself, or once per episode of a shard job (then the shard's marker).

    An :class:`Ego2RobotError` (bad input, bad params, a VLM that stays down) or an
    ``OSError`` (a write that fails: disk full, quota) becomes one ``ERROR`` line and exit
    status 1; anything else is a bug and keeps its traceback."""
    handlers: list[logging.Handler] = [logging.StreamHandler(sys.stderr)]
    if smk.log:
        handlers.append(logging.FileHandler(str(smk.log[0]), mode="w"))
    logging.basicConfig(
        level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s", handlers=handlers, force=True
    )
    params = smk.params.keys() if hasattr(smk.params, "keys") else []
    try:
        _remove_stale(list(smk.output))
        if "unit" in params:
            jobs = episode_jobs(smk)
            for number, job in enumerate(jobs, 1):
                log.info("episode %d/%d of the shard: %s", number, len(jobs), job.wildcards.episode)
                for path in job.output.values():
                    Path(path).parent.mkdir(parents=True, exist_ok=True)
                _remove_stale(list(job.output.values()))
                function(job)
            write_shard_marker(smk.output.shard, jobs)
        elif "dataset_unit" in params:
            function(dataset_job(smk))
        else:
            function(smk)
    except Ego2RobotError as exc:
        log.error("%s", exc)
        raise SystemExit(1) from None
    except OSError as exc:  # a full disk, a quota, a file-size limit, a vanished mount
        # write() errors carry no file name: name the job's outputs instead.
        where = exc.filename or "writing " + ", ".join(str(path) for path in smk.output)
        log.error("%s: %s", where, exc.strerror or exc)
        raise SystemExit(1) from None


def ingest_episode(smk: Any) -> None:
    """Rule ``ingest_episode``: write ``data/episodes/{source}/{episode}``."""
    from ego2robot import sources

    source, episode = smk.wildcards.source, smk.wildcards.episode
    cfg = smk.params.source
    log.info("ingest %s/%s with adapter %s", source, episode, cfg["adapter"])
    sources.adapter(cfg["adapter"], source).ingest(cfg, source, episode, smk.output.episode)
    log.info("wrote %s", smk.output.episode)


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
    reach_map = build_reach_map(
        robot, cfg["voxel_size_m"], cfg["orientation_bins"], cfg["roll_bins"], cfg["joint_samples"], cfg["seed"]
    )
    save_reach_map(reach_map, smk.output.reach_map)
    log.info(
        "reach map %s: %s cells, %.1f %% reachable, %.1f s",
        smk.wildcards.morphology,
        reach_map.occupancy.shape,
        100 * reach_map.occupancy.mean(),
        time.perf_counter() - start,
    )


def base_job(smk: Any) -> None:
    """Rule ``base_episode``: ``data/robot/{source}/{episode}/{morphology}/base.json``."""
    from ego2robot.base_search import stage

    stage.run(
        smk.input.episode,
        smk.input.gripper,
        smk.input.reach_map,
        smk.wildcards.morphology,
        smk.output.base,
        smk.params.base_search,
        smk.params.ik,
    )


def masks_job(smk: Any) -> None:
    """Rule ``masks_episode``: ``data/visual/{source}/{episode}/masks.npz``."""
    from functools import partial

    from ego2robot.hands import make_estimator
    from ego2robot.visual.masks import stage

    landmarker = partial(make_estimator, {"estimator": "builtin", "settings": {"builtin": smk.params.landmarker or {}}})
    stage.run_masks(smk.input.episode, smk.output.masks, smk.params.masks, landmarker)


def inpaint_job(smk: Any) -> None:
    """Rule ``inpaint_episode``: ``data/visual/{source}/{episode}/inpaint.npz``."""
    from ego2robot.visual.removal import stage

    adjacent = getattr(smk.params, "adjacent", None)  # Path B only: {"before": [...], "after": [...]}
    stage.run_inpaint(smk.input.episode, smk.input.masks, smk.output.inpaint, smk.params.inpaint, adjacent)


def depth_job(smk: Any) -> None:
    """Rule ``depth_episode``: ``data/visual/{source}/{episode}/depth.npz``."""
    from ego2robot.visual import depth_stage

    result = depth_stage.run_depth(
        smk.input.episode, smk.input.gripper, smk.input.masks, smk.output.depth, smk.params.depth
    )
    log.info("scene depth: %s", result.kind)


def render_job(smk: Any) -> None:
    """Rule ``render_episode``: composite video, joints and L1 facts of one morphology."""
    from pathlib import Path

    from ego2robot.render import stage

    out_dir = Path(smk.output.video).parent
    params = {
        "ik": smk.params.ik,
        "render": smk.params.render,
        "composite": smk.params.composite,
        "person_visible": smk.params.person_visible,
    }
    stage.render_episode(
        smk.input.episode,
        smk.input.gripper,
        smk.input.base,
        smk.input.masks,
        smk.input.inpaint,
        smk.input.depth,
        smk.wildcards.morphology,
        out_dir,
        params,
    )


def hands_job(smk: Any) -> None:
    """Rule ``hands_video``: ``data/hands/{source}/{video}`` (Path B)."""
    from ego2robot.hands import stage

    stage.run_hands(
        smk.wildcards.source,
        smk.wildcards.video,
        smk.params.source,
        smk.params.hands,
        smk.output.hands,
        smk.params.masks,
    )


def segment_job(smk: Any) -> None:
    """Checkpoint ``segment_video``: ``data/segments/{source}/{video}.json``."""
    from ego2robot.hands import segmentation

    segments = segmentation.run_segment(
        smk.input.hands, smk.output.segments, smk.params.segment, smk.params.vlm, smk.params.grasp
    )
    log.info("%s/%s: %d episode(s)", smk.wildcards.source, smk.wildcards.video, len(segments))


def episode_from_segment_job(smk: Any) -> None:
    """Rule ``episode_from_segment``: ``data/episodes/{source}/{video}-{k}``."""
    from ego2robot.hands import segmentation

    episode = f"{smk.wildcards.video}-{smk.wildcards.k}"
    segmentation.cut_episode(smk.input.hands, smk.input.segments, episode, smk.output.episode)


def _dataset_items(smk: Any) -> list[tuple[str, str, str]]:
    """(episode dir, render dir, audit file) per episode of a per-dataset job."""
    from pathlib import Path

    return [
        (str(e), str(Path(f).parent), str(a)) for e, f, a in zip(smk.input.episodes, smk.input.frames, smk.input.audits)
    ]


def audit_job(smk: Any) -> None:
    """Rule ``audit_episode``: ``data/curate/{source}/{morphology}/l3/{episode}.json``."""
    import json

    from ego2robot.curation import l3
    from ego2robot.io import episode as episode_io
    from ego2robot.io.atomic import write_text_atomic

    meta = episode_io.read_meta(smk.input.episode)
    settings = l3.L3Settings.from_params(smk.params.l3)
    record = l3.audit_video(smk.input.video, meta.instruction, meta.fps, meta.num_frames, settings, smk.params.vlm)
    record.update(source=meta.source, episode=meta.episode, morphology=smk.wildcards.morphology)
    write_text_atomic(smk.output.audit, json.dumps(record, indent=1) + "\n")
    log.info("L3 %s/%s/%s: %s", meta.source, meta.episode, smk.wildcards.morphology, record["status"])


def curate_job(smk: Any) -> None:
    """Rule ``curate_dataset``: ``data/curate/{source}/{morphology}/`` frames + report."""
    from pathlib import Path

    from ego2robot.curation import stage

    title = f"{smk.wildcards.source} / {smk.wildcards.morphology}"
    settings = stage.CurationSettings.from_params(smk.params.curation)
    stage.run_curation(_dataset_items(smk), Path(smk.output.frames).parent, settings, title)


def export_job(smk: Any) -> None:
    """Rule ``export_dataset``: ``data/export/{source}/{morphology}`` (LeRobot v3.0)."""
    from pathlib import Path

    from ego2robot.export import stage

    stage.run_export(
        _dataset_items(smk),
        Path(smk.input.curated).parent,
        smk.output.dataset,
        smk.wildcards.source,
        smk.wildcards.morphology,
        smk.params.source,
        stage.ExportSettings.from_params(smk.params.export),
    )


def manifests_job(smk: Any) -> None:
    """Rule ``manifests``: ``data/manifests/<ratio>.json`` and ``.md``."""
    from pathlib import Path

    from ego2robot.export import manifests, stage

    infos = [str(Path(d) / "meta" / "info.json") for d in smk.input.datasets]
    mix = manifests.MixSettings.from_params(smk.params.mix)
    stage.run_manifests(infos, Path(smk.output.manifests[0]).parent, mix)


def report_job(smk: Any) -> None:
    """Rule ``report_dataset``: the report figures of one (source, morphology)."""
    from ego2robot.report import stage

    keys = ("episodes", "masks", "inpaint", "videos", "gripper", "base")
    items = [
        dict(zip(("episode", "masks", "inpaint", "composite", "gripper", "base"), row))
        for row in zip(*(smk.input[k] for k in keys))
    ]
    stage.run_report(items, smk.input.report, {k: smk.output[k] for k in ("sheet", "trajectory", "base", "curation")})
