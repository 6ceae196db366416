"""Shared test helpers: a throw-away copy of the repository and Snakemake/DVC runners.

Copying and configuring the copy (``copy_repo``, ``set_params``, ``copy_tree_files``,
``git``) and the configurations of the test runs (``SMALL_SYNTHETIC``, ``SHARED_RUN``,
``TEST_INPAINT``) live in :mod:`ego2robot.evaluation.workspace`, which the benchmarks use
too; they are imported here under their names."""

from __future__ import annotations

import copy
import functools
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import yaml

from ego2robot.evaluation.workspace import (  # noqa: F401  (names the tests import from here)
    REPO,
    SHARED_DATA,
    SHARED_RUN,
    SMALL_SYNTHETIC,
    TEST_INPAINT,
    copy_repo,
    copy_tree_files,
    git,
    set_params,
)
from ego2robot.evaluation.workspace import workflow_env as _env
from ego2robot.io import video
from ego2robot.sources import synthetic
from ego2robot.versioning.records import RECORDS_FILE

BIN = Path(sys.executable).parent

SHARED_MORPHOLOGIES = SHARED_RUN["robots"]["use"]
# The configuration of the DVC-reproduced repository (tests/conftest.py::reproduced_repo),
# which the SLURM test's run is compared with: one 1-second right-hand episode, one arx_l5.
REPRODUCED_CONFIG = {"sources": {"synthetic": SMALL_SYNTHETIC}, "robots": {"use": "arx1"}}
PROFILE = ("--cores", "2", "--workflow-profile", "workflow/profiles/default")


@functools.cache
def _generated_once(cfg_json: str, episode: str) -> synthetic.SyntheticEpisode:
    return synthetic.generate(json.loads(cfg_json), "synthetic", episode)


def generated_episode(cfg: dict, episode: str) -> synthetic.SyntheticEpisode:
    """``synthetic.generate(cfg, "synthetic", episode)``, rendered once per test process
    (a ground-truth episode costs ~15 CPU-s of software rendering and eight modules read the
    same four): every caller gets its own deep copy, so no test can change another's arrays.
    Tests of ``generate`` itself (determinism by seed) call it directly."""
    return copy.deepcopy(_generated_once(json.dumps(cfg, sort_keys=True), episode))


def shared_config_repo(dest: Path, extra: dict | None = None) -> Path:
    """A copy of the repository configured like the shared finished run (``SHARED_RUN``),
    with ``extra`` merged on top."""
    repo = copy_repo(dest)
    set_params(repo, SHARED_RUN)
    if extra:
        set_params(repo, extra)
    return repo


def edit_param(repo: Path, dotted: str, value) -> None:
    """Set one ``params.yaml`` key (``curation.l2.max_invalid_ratio``) in ``repo``."""
    params = yaml.safe_load((repo / "params.yaml").read_text())
    node = params
    *path, last = dotted.split(".")
    for key in path:
        node = node[key]
    node[last] = value
    (repo / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))


def snakemake(
    repo: Path, *args: str, check: bool = True, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess:
    """Run Snakemake in ``repo`` (with extra environment ``env``); output is captured as text."""
    result = subprocess.run(
        [sys.executable, "-m", "snakemake", *args],
        cwd=repo,
        env={**_env(), **(env or {})},
        capture_output=True,
        text=True,
    )
    if check and result.returncode != 0:
        raise AssertionError(f"snakemake {' '.join(args)} failed:\n{result.stdout}\n{result.stderr}")
    return result


def dvc(repo: Path, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Run DVC in ``repo``."""
    result = subprocess.run([str(BIN / "dvc"), *args], cwd=repo, env=_env(), capture_output=True, text=True)
    if check and result.returncode != 0:
        raise AssertionError(f"dvc {' '.join(args)} failed:\n{result.stdout}\n{result.stderr}")
    return result


AGGREGATE_RULES = {
    "all",
    "ingest",
    "action",
    "reach",
    "base",
    "visual",
    "render",
    "curate",
    "export_datasets",
    "export",
    "report_figures",
}


def jobs_run(repo: Path, since: float) -> set[tuple[str, str]]:
    """(rule, wildcards) of every job Snakemake ran in ``repo`` after time ``since``, read from
    its own run logs (``.snakemake/log/*.snakemake.log``); aggregate target rules left out."""
    jobs: set[tuple[str, str]] = set()
    for log in sorted((repo / ".snakemake" / "log").glob("*.snakemake.log")):
        if log.stat().st_mtime < since:
            continue
        lines = log.read_text().splitlines()
        for i, line in enumerate(lines):
            m = re.match(r"^\s*(?:local)?(?:rule|checkpoint) (\w+):\s*$", line)
            if not m or m.group(1) in AGGREGATE_RULES:
                continue
            wildcards = ""
            for follow in lines[i + 1 :]:
                if not follow.strip() or re.match(r"^\s*(?:local)?(?:rule|checkpoint) \w+:\s*$", follow):
                    break
                w = re.match(r"^\s*wildcards: (.*)$", follow)
                if w:
                    wildcards = w.group(1).strip()
            jobs.add((m.group(1), wildcards))
    return jobs


def _tables(root):
    return sorted(p.relative_to(root) for p in (root / "data").rglob("*.parquet"))


def _nan_free(value):
    if isinstance(value, float) and value != value:
        return "NaN"
    if isinstance(value, list):
        return [_nan_free(v) for v in value]
    if isinstance(value, dict):
        return {k: _nan_free(v) for k, v in value.items()}
    return value


def _same_table(x, y) -> bool:
    """Equal schemas and values, NaN equal to NaN (pyarrow's ``equals`` says NaN != NaN)."""
    return x.schema == y.schema and _nan_free(x.to_pylist()) == _nan_free(y.to_pylist())


def _bookkeeping(path: Path) -> bool:
    """Files only one way of running writes: shard markers (a sharded run) and the
    Snakemake records ``ego2robot finish-stage`` exports into each stage's folder (a run
    under ``dvc repro``)."""
    return "_shards" in path.parts or path.name == RECORDS_FILE


def assert_same_outputs(a: Path, b: Path) -> None:
    """Two runs' outputs are the same: every Parquet table and JSON file under ``data/`` of
    ``a`` equal in ``b``, every video decoding to the same frames (``_bookkeeping`` files
    left out)."""
    names = _tables(a)
    assert names and names == _tables(b)
    for name in names:
        assert _same_table(pq.read_table(a / name), pq.read_table(b / name)), name
    for name in sorted(p.relative_to(a) for p in (a / "data").rglob("*.json") if not _bookkeeping(p)):
        assert json.loads((a / name).read_text()) == json.loads((b / name).read_text()), name
    videos = sorted(p.relative_to(a) for p in (a / "data").rglob("*.mp4"))
    assert videos
    for name in videos:
        assert np.array_equal(video.read_frames(a / name), video.read_frames(b / name)), name


# Loaded by every Python process of a run (Snakemake and each job) through PYTHONPATH: an
# inet connection attempt is recorded in $E2R_NETWORK_LOG, then refused.
BLOCK_NETWORK = """
import os, socket
_connect = socket.socket.connect
def _refuse(self, address):
    if self.family in (socket.AF_INET, socket.AF_INET6):
        with open(os.environ["E2R_NETWORK_LOG"], "a") as log:
            log.write(f"{os.getpid()} {address}\\n")
        raise OSError("network blocked by the test")
    return _connect(self, address)
socket.socket.connect = _refuse
"""


def network_blocked_env(folder: Path) -> tuple[dict[str, str], Path]:
    """Environment for a run in which every inet connection is refused and logged; returns
    it and the (empty) log file."""
    site = folder / "site"
    site.mkdir(parents=True)
    (site / "sitecustomize.py").write_text(BLOCK_NETWORK)
    attempts = folder / "connections.log"
    attempts.touch()
    return {"PYTHONPATH": str(site), "E2R_NETWORK_LOG": str(attempts)}, attempts
