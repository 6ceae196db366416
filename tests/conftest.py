from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from filelock import FileLock

from ego2robot import config
from ego2robot.sources import synthetic
from tests.helpers import PROFILE, generated_episode, network_blocked_env, shared_config_repo, snakemake

# The synthetic source exactly as params.yaml ships it: the ground-truth checks hold for the demo data.
GT_CONFIG = config.load_params()["sources"]["synthetic"]


@pytest.fixture(scope="session", params=["right-000", "left-000", "bimanual-000"])
def synthetic_episode(request) -> synthetic.SyntheticEpisode:
    """One in-memory synthetic episode per hand configuration (before any encoding)."""
    return generated_episode(GT_CONFIG, request.param)


@dataclass(frozen=True)
class FinishedRun:
    """The workflow run every test that needs finished outputs reads (never writes)."""

    repo: Path  # a copy of the repository, configured with tests.helpers.SHARED_RUN, run to `rule all`
    connections: str  # inet connection attempts its processes made (the run had no VLM endpoint)


def _shared_root(tmp_path_factory) -> Path:
    """A folder every pytest-xdist worker of this test run sees (the workers' base temp
    folders are siblings in it); the plain base temp folder without xdist."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


@pytest.fixture(scope="session")
def finished_run(tmp_path_factory) -> FinishedRun:
    """``snakemake --cores 2`` on the shared small configuration, made once per test run:
    the first worker to ask builds it under a file lock, the others wait and read it. Every
    inet connection is refused and logged during the run (tests/test_secrets_network.py reads
    the log). A failed build is recorded so the other worker fails at once with the same
    message instead of building again."""
    root = _shared_root(tmp_path_factory) / "finished_run"
    root.mkdir(exist_ok=True)
    done, failed = root / "done", root / "failed"
    with FileLock(str(root / "build.lock")):
        if failed.exists():
            pytest.fail(f"the shared finished run failed:\n{failed.read_text()}")
        if not done.exists():
            repo = shared_config_repo(root / "repo")
            env, attempts = network_blocked_env(root / "network")
            start = time.monotonic()
            try:
                snakemake(repo, *PROFILE, env=env)
            except AssertionError as error:
                failed.write_text(str(error))
                raise
            done.write_text(f"{time.monotonic() - start:.1f}")  # seconds the build took, for a reader of the folder
    return FinishedRun(repo=root / "repo", connections=(root / "network/connections.log").read_text())


# -- distribution over pytest-xdist workers (make test: -n 2 --no-loadscope-reorder) ---------

# Modules whose tests stand alone (each builds what it needs, or reads the session-wide
# finished run): each test is a work unit of its own, so the two workers share the module.
# Every other module is one work unit, so its module-scoped fixtures are built once.
SPLIT_MODULES = {"test_workflow.py", "test_secrets_network.py", "test_export_workflow.py", "test_shards.py",
                 "test_sources.py"}  # fmt: skip

# The longest work units (as ``work_unit`` names them), longest first (docs/testing.md has
# the measured table): handed out first so that neither worker is left alone with a long
# unit at the end. The first two go to different workers; the finished run is built by
# whichever test asks for it first.
RUN_FIRST = [
    "tests/test_export_workflow.py::test_the_demo_run_twice_gives_identical_outputs",
    "tests/test_bad_inputs.py",
    "tests/test_versioning.py",
    "tests/test_crash_safety.py",
    "tests/test_incremental.py",
    "tests/test_slurm.py",
    "tests/test_shards.py::test_sharded_run_equals_per_episode_run_and_reruns_nothing",
    "tests/test_workflow.py::test_path_b_runs_from_a_raw_video_to_the_composite",
    "tests/test_secrets_network.py::test_the_api_key_is_sent_but_never_written_anywhere",
]


def work_unit(nodeid: str) -> str:
    """The xdist work unit of a test: its module (``tests/test_x.py``), or the test itself
    in SPLIT_MODULES."""
    module = nodeid.split("::", 1)[0]
    return nodeid if module.rsplit("/", 1)[-1] in SPLIT_MODULES else module


def pytest_xdist_make_scheduler(config, log):
    """Schedule work units as ``work_unit`` cuts them (pytest-xdist's own ``loadgroup`` marks
    do not reach its scheduler under pytest 9: the node-id suffix it relies on is ignored)."""
    from xdist.scheduler import LoadScopeScheduling

    class WorkUnitScheduling(LoadScopeScheduling):
        def _split_scope(self, nodeid: str) -> str:
            return work_unit(nodeid)

    return WorkUnitScheduling(config, log)


def pytest_collection_modifyitems(config, items):
    """The longest work units first; a unit's tests stay together and in their collected
    order (the scheduler hands units out in this order with --no-loadscope-reorder)."""
    first_seen: dict[str, int] = {}
    for index, item in enumerate(items):
        first_seen.setdefault(work_unit(item.nodeid), index)
    rank = {unit: i for i, unit in enumerate(RUN_FIRST)}

    def order(item: pytest.Item) -> tuple[int, int]:
        unit = work_unit(item.nodeid)
        return rank.get(unit, len(rank)), first_seen[unit]

    items.sort(key=order)
