"""How long Snakemake takes to plan the workflow, and how much memory, as the source grows.

For each size, a copy of the repository gets a synthetic source listing that many episodes
(listing only: ``snakemake -n`` builds the DAG of every job without running any) and all 15
morphologies; the dry run's wall time and peak memory (its process tree's max RSS, from
``resource.getrusage``) are printed, one line per size, the last line for the largest:

    dag episodes=<n> jobs=<jobs> seconds=<s> peak_gb=<g>

A size whose plan does not finish within ``--timeout-s`` prints ``seconds>timeout``.

    python benchmarks/dag.py [--sizes 100 1000 10000 100000 338000] [--timeout-s 600]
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

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from tests.helpers import copy_repo, set_params  # noqa: E402


def plan(repo: Path, episodes: int, timeout_s: float) -> tuple[float | None, float, int]:
    """(seconds or None on timeout, peak GB of the dry run, jobs planned)."""
    set_params(repo, {"sources": {"synthetic": {"episodes": {"right": episodes, "left": 0, "bimanual": 0}}},
                      "robots": {"use": "all15"}})  # fmt: skip
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    start = time.perf_counter()
    try:
        result = subprocess.run([sys.executable, "-m", "snakemake", "-n", "--cores", "1", "--quiet", "rules"],
                                cwd=repo, capture_output=True, text=True, timeout=timeout_s)  # fmt: skip
    except subprocess.TimeoutExpired:
        return None, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1e6, 0
    seconds = time.perf_counter() - start
    peak_gb = max(before, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1e6  # ru_maxrss is in KiB
    match = re.search(r"^total\s+(\d+)$", result.stdout, re.M)
    return seconds, peak_gb, int(match.group(1)) if match else 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 1000, 10000, 100000, 338000])
    parser.add_argument("--timeout-s", type=float, default=600.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        repo = copy_repo(Path(tmp) / "repo")
        for n in args.sizes:
            seconds, peak_gb, jobs = plan(repo, n, args.timeout_s)
            shown = f"seconds={seconds:.1f}" if seconds is not None else f"seconds>{args.timeout_s:.0f}"
            print(f"dag episodes={n} jobs={jobs} {shown} peak_gb={peak_gb:.2f}", flush=True)
            if seconds is None:
                break


if __name__ == "__main__":
    main()
