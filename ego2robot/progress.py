"""Progress of long jobs into their logs, and the one-screen summary at the end of a run.

:func:`progress` wraps an iterable in a ``tqdm`` bar whose lines go through :mod:`logging`
(so into the rule's ``log:`` file, which :func:`ego2robot.workflow.run_job` routes), at most
every ``interval_s`` seconds, so a cluster log shows how far a long render has come without
being flooded. :func:`run_summary` reads what the run left under ``data/`` and ``logs/``.
"""

from __future__ import annotations

import contextlib
import csv
import json
import logging
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TypeVar

from tqdm import tqdm

T = TypeVar("T")
log = logging.getLogger("ego2robot.progress")


class _LogLines:
    """A file-like sink for tqdm that logs each refreshed bar as one line."""

    def write(self, text: str) -> None:
        text = text.strip("\r\n ")
        if text:
            log.info("%s", text)

    def flush(self) -> None:
        pass


def progress(
    items: Iterable[T], total: int | None = None, desc: str = "", unit: str = "frame", interval_s: float = 10.0
) -> Iterator[T]:
    """``items`` with a progress bar logged at most every ``interval_s`` seconds."""
    yield from tqdm(
        items,
        total=total,
        desc=desc,
        unit=unit,
        file=_LogLines(),
        mininterval=interval_s,
        ascii=True,
        ncols=80,
        leave=True,
    )


def _stage_seconds(benchmarks: Path) -> dict[str, tuple[int, float]]:
    out: dict[str, tuple[int, float]] = {}
    if not benchmarks.is_dir():
        return out
    for tsv in benchmarks.rglob("*.tsv"):
        stage = tsv.relative_to(benchmarks).parts[0].removesuffix(".tsv")
        try:
            with open(tsv) as handle:
                rows = list(csv.DictReader(handle, delimiter="\t"))
            seconds = sum(float(r["s"]) for r in rows)
        except (OSError, KeyError, ValueError):
            continue
        jobs, total = out.get(stage, (0, 0.0))
        out[stage] = (jobs + 1, total + seconds)
    return out


def failures(root: str | Path = ".") -> list[dict[str, str]]:
    """The one-line errors of the jobs whose last run failed: every ``ERROR`` line of the job
    logs under ``logs/`` (a job's log is rewritten when it runs again, so fixed jobs drop out)."""
    out = []
    for log_file in sorted((Path(root) / "logs").rglob("*.log")):
        try:
            lines = log_file.read_text(errors="replace").splitlines()
        except OSError:
            continue
        for line in lines:
            if " ERROR " in line:
                out.append({"log": str(log_file.relative_to(root)), "error": line.split(" ERROR ", 1)[1].strip()})
    return out


def write_failures(root: str | Path = ".") -> list[dict[str, str]]:
    """``data/failures.json``: what failed and why (empty list when nothing did)."""
    from ego2robot.io.atomic import write_text_atomic

    found = failures(root)
    target = Path(root) / "data" / "failures.json"
    target.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(target, json.dumps(found, indent=1) + "\n")
    return found


def run_summary(root: str | Path = ".") -> str:
    """Episodes, frames, morphologies, curation kept/removed and time per stage, as text."""
    root = Path(root)
    episodes = sorted((root / "data/episodes").glob("*/*/episode.json"))
    frames = 0
    for meta in episodes:
        with contextlib.suppress(OSError, ValueError, KeyError):
            frames += int(json.loads(meta.read_text())["num_frames"])
    reports = sorted((root / "data/curate").glob("*/*/report.json"))
    kept_ep = total_ep = kept_fr = total_fr = 0
    morphologies = set()
    for rep_file in reports:
        rep = json.loads(rep_file.read_text())
        morphologies.add(rep_file.parent.name)
        kept_ep += rep["episodes"]["kept"]
        total_ep += rep["episodes"]["total"]
        kept_fr += rep["frames"]["kept"]
        total_fr += rep["frames"]["total"]
    exported = sorted((root / "data/export").glob("*/*/meta/info.json"))
    infos = [json.loads(p.read_text()) for p in exported]
    out_frames = sum(info["total_frames"] for info in infos)
    short = [info.get("ego2robot", {}).get("short_episodes_dropped", {}) for info in infos]
    short_ep, short_fr = sum(s.get("episodes", 0) for s in short), sum(s.get("frames", 0) for s in short)
    lines = [
        "",
        "Ego2Robot run summary",
        "=" * 21,
        f"episodes: {len(episodes)} ({frames} frames) from {len({p.parent.parent.name for p in episodes})} source(s)",
        f"morphologies: {len(morphologies)}",
        f"curation: {kept_ep}/{total_ep} (episode, morphology) pairs kept, {kept_fr}/{total_fr} frames kept "
        f"({total_fr - kept_fr} removed)",
        f"exported: {len(exported)} LeRobot datasets, {out_frames} frames (data/export/); "
        f"{short_ep} episodes ({short_fr} frames) shorter than export.min_episode_s dropped",
        "",
        f"{'stage':<12}{'jobs':>6}{'seconds':>10}",
    ]
    for stage, (jobs, seconds) in sorted(_stage_seconds(root / "logs/benchmarks").items()):
        lines.append(f"{stage:<12}{jobs:>6}{seconds:>10.1f}")
    failed = failures(root)
    if failed:
        lines += ["", f"{len(failed)} failed job(s) (data/failures.json):"]
        lines += [f"  {f['log']}: {f['error']}" for f in failed[:10]]
    lines.append("")
    return "\n".join(lines)
