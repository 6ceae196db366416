"""How long Snakemake takes to plan the workflow, and how much memory, as the source grows.

For each size, a copy of the repository gets a synthetic source listing that many episodes
(listing only: ``snakemake -n`` builds the DAG of every job without running any), all 15
morphologies and ``workflow.episodes_per_job`` = ``--episodes-per-job`` (default 1000: a
shard of EgoDex-sized episodes is about 2.5 hours of video); the dry run's wall time and
peak memory (its process tree's max RSS, from ``resource.getrusage``) are printed, one line
per size, and the last line repeats the largest:

    dag episodes=<n> seconds=<s> peak_gb=<g> jobs=<jobs> episodes_per_job=<k>
    ...
    dag episodes=<largest> seconds=<s> peak_gb=<g>

A size whose plan does not finish within ``--timeout-s`` prints ``seconds>timeout``.
``--episodes-per-job 1`` is the unsharded baseline (one job per episode and morphology).

    python benchmarks/dag.py [--sizes 1000 10000 100000 338000] [--episodes-per-job 1000]
"""

from __future__ import annotations

import argparse
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ego2robot.evaluation.workspace import copy_repo, set_params


def plan(repo: Path, episodes: int, episodes_per_job: int, timeout_s: float) -> tuple[float | None, float, int]:
    """(seconds or None on timeout, peak GB of the dry run, jobs planned)."""
    set_params(
        repo,
        {
            "sources": {"synthetic": {"episodes": {"right": episodes, "left": 0, "bimanual": 0}}},
            "robots": {"use": "all15"},
            "workflow": {"episodes_per_job": episodes_per_job},
        },
    )
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    start = time.perf_counter()
    try:
        result = subprocess.run(
            [sys.executable, "-m", "snakemake", "-n", "--cores", "1", "--quiet", "rules"],
            cwd=repo,
            capture_output=True,
            text=True,
            timeout=timeout_s,
        )
    except subprocess.TimeoutExpired:
        return None, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1e6, 0
    seconds = time.perf_counter() - start
    peak_gb = max(before, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1e6  # ru_maxrss is in KiB
    match = re.search(r"^total\s+(\d+)$", result.stdout, re.M)
    return seconds, peak_gb, int(match.group(1)) if match else 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000, 338000])
    parser.add_argument("--episodes-per-job", type=int, default=1000)
    parser.add_argument("--timeout-s", type=float, default=600.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        repo = copy_repo(Path(tmp) / "repo", shipped=True)
        last = ""
        for n in args.sizes:
            seconds, peak_gb, jobs = plan(repo, n, args.episodes_per_job, args.timeout_s)
            shown = f"seconds={seconds:.1f}" if seconds is not None else f"seconds>{args.timeout_s:.0f}"
            last = f"dag episodes={n} {shown} peak_gb={peak_gb:.2f}"
            print(f"{last} jobs={jobs} episodes_per_job={args.episodes_per_job}", flush=True)
            if seconds is None:
                break
        print(last)


if __name__ == "__main__":
    main()
