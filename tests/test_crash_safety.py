"""A workflow killed with SIGKILL mid-run, then unlocked and rerun, ends with the outputs of
an uninterrupted run, and nothing half-written anywhere."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from tests.helpers import PROFILE, _env, assert_same_outputs, shared_config_repo, snakemake


def _leftovers(repo) -> list[str]:
    """Temporaries of atomic writes (``.<name>.tmp-<pid>-<id>``) anywhere under data/."""
    return sorted(str(p.relative_to(repo)) for p in (repo / "data").rglob(".*.tmp-*"))


@pytest.mark.slow
def test_sigkill_mid_run_then_rerun_equals_an_uninterrupted_run(finished_run, tmp_path):
    reference = finished_run.repo  # the uninterrupted run of the same configuration
    crashed = shared_config_repo(tmp_path / "crashed")

    run = subprocess.Popen([sys.executable, "-m", "snakemake", *PROFILE], cwd=crashed, env=_env(),
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)  # fmt: skip
    # Kill the whole process group (Snakemake and its running jobs) once the robot stage
    # has begun, i.e. while render jobs are writing their videos.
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
    assert _leftovers(crashed) == []
    assert_same_outputs(reference, crashed)
    again = snakemake(crashed, "-n", *PROFILE)
    assert "Nothing to be done" in again.stdout + again.stderr
