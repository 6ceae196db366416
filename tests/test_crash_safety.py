"""A workflow killed with SIGKILL mid-run, then unlocked and rerun, ends with the outputs of
an uninterrupted run, and nothing half-written anywhere; the same second run is the
determinism check (two runs of one configuration give identical outputs)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.helpers import PROFILE, _env, assert_same_outputs, shared_config_repo, snakemake


def _leftovers(repo) -> list[str]:
    """Temporaries of atomic writes (``.<name>.tmp-<pid>-<id>``) anywhere under data/."""
    return sorted(str(p.relative_to(repo)) for p in (repo / "data").rglob(".*.tmp-*"))


@pytest.fixture(scope="module")
def resumed(tmp_path_factory) -> Path:
    """A second run of the shared configuration in a fresh copy, killed with SIGKILL (the whole
    process group: Snakemake and its running jobs) once the robot stage has begun, i.e. while
    render jobs are writing their videos, then unlocked and run to the end. Every output in it
    was computed by its own processes, before or after the kill; none is copied."""
    crashed = shared_config_repo(tmp_path_factory.mktemp("crash") / "crashed")
    run = subprocess.Popen(
        [sys.executable, "-m", "snakemake", *PROFILE],
        cwd=crashed,
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    started = crashed / "data/robot/synthetic/right-000/viperx/base.json"
    deadline = time.monotonic() + 600
    while not started.exists() and run.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert run.poll() is None, "the run finished before it could be killed"
    os.killpg(run.pid, signal.SIGKILL)
    run.wait()
    assert not (crashed / "data/manifests/ego1_robot1.json").exists()

    snakemake(crashed, "--unlock", *PROFILE)
    snakemake(crashed, *PROFILE)
    return crashed


@pytest.mark.slow
def test_sigkill_mid_run_then_rerun_equals_an_uninterrupted_run(finished_run, resumed):
    assert _leftovers(resumed) == []
    assert_same_outputs(finished_run.repo, resumed)  # the uninterrupted run of the same configuration
    again = snakemake(resumed, "-n", *PROFILE)
    assert "Nothing to be done" in again.stdout + again.stderr


@pytest.mark.slow
def test_the_demo_run_twice_gives_identical_outputs(finished_run, resumed):
    """Determinism: a second run of the same configuration in a fresh copy (the resumed run
    above, whose every output its own processes computed) writes equal Parquet tables and
    JSON files and videos that decode to the same frames (every random draw is seeded)."""
    assert_same_outputs(finished_run.repo, resumed)
