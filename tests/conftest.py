from __future__ import annotations

import os
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest
from filelock import FileLock

from ego2robot import config
from ego2robot.sources import synthetic
from tests.helpers import (
    PROFILE,
    REPRODUCED_CONFIG,
    copy_repo,
    dvc,
    generated_episode,
    git,
    network_blocked_env,
    set_params,
    shared_config_repo,
    snakemake,
)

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


def _built_once(tmp_path_factory, name: str, build: Callable[[Path], None]) -> Path:
    """``root/name`` with ``build(root/name/repo)`` done once per test run: the first
    pytest-xdist worker to ask builds it under a file lock, the others wait and read it. A
    failed build is recorded so the other worker fails at once with the same message
    instead of building again."""
    root = _shared_root(tmp_path_factory) / name
    root.mkdir(exist_ok=True)
    done, failed = root / "done", root / "failed"
    with FileLock(str(root / "build.lock")):
        if failed.exists():
            pytest.fail(f"the shared {name} failed:\n{failed.read_text()}")
        if not done.exists():
            start = time.monotonic()
            try:
                build(root / "repo")
            except AssertionError as error:
                failed.write_text(str(error))
                raise
            done.write_text(f"{time.monotonic() - start:.1f}")  # seconds the build took, for a reader of the folder
    return root


@pytest.fixture(scope="session")
def finished_run(tmp_path_factory) -> FinishedRun:
    """``snakemake --cores 2`` on the shared small configuration, made once per test run
    (``_built_once``). Every inet connection is refused and logged during the run
    (tests/test_secrets_network.py reads the log)."""

    def build(repo: Path) -> None:
        env, _ = network_blocked_env(repo.parent / "network")
        snakemake(shared_config_repo(repo), *PROFILE, env=env)

    root = _built_once(tmp_path_factory, "finished_run", build)
    return FinishedRun(repo=root / "repo", connections=(root / "network/connections.log").read_text())


@dataclass(frozen=True)
class ReproducedRepo:
    """The small configuration (``REPRODUCED_CONFIG``: ``SMALL_SYNTHETIC``, one arx_l5) run
    with ``dvc repro`` and committed, once per test run; tests take a copy each (``copy_to``)
    or read it (the SLURM test compares its run with it)."""

    pristine: Path
    first_repro: str  # stdout of that first `dvc repro`

    def copy_to(self, dest: Path) -> Path:
        """A copy with hard links, modification times and the Git and DVC folders kept
        (``cp -a``): Snakemake and DVC see it as up to date as the original."""
        subprocess.run(["cp", "-a", str(self.pristine), str(dest)], check=True)
        return dest


@pytest.fixture(scope="session")
def reproduced_repo(tmp_path_factory) -> ReproducedRepo:
    """The DVC tests' starting point (tests/test_versioning.py, tests/test_incremental.py)
    and the SLURM test's local reference: one first ``dvc repro`` of the small configuration
    instead of one per test."""

    def build(repo: Path) -> None:
        copy_repo(repo)
        set_params(repo, REPRODUCED_CONFIG)
        git(repo, "commit", "-qam", "small config")
        (repo.parent / "first_repro.txt").write_text(dvc(repo, "repro").stdout)
        git(repo, "add", "-A")
        git(repo, "commit", "-qm", "reproduced")

    root = _built_once(tmp_path_factory, "reproduced_repo", build)
    return ReproducedRepo(pristine=root / "repo", first_repro=(root / "first_repro.txt").read_text())


# -- one thread pool per core ------------------------------------------------------------------

# Thread-pool sizes of the native libraries a test process uses: OpenBLAS/MKL/OpenMP
# (NumPy, SciPy's least squares, torch) and OpenCV. Each would otherwise start one thread per
# core in each xdist worker, and on two cores two workers oversubscribe them: OpenBLAS's
# threads spin while they wait, measured 3-5x slower on the Path B temporal optimisation
# with the other core busy (docs/testing.md). Snakemake sets the BLAS ones per job itself.
THREAD_POOL_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OPENCV_FOR_THREADS_NUM")


def pytest_configure(config):
    """Before anything runs, clear what a SLURM test cluster killed mid-run left behind
    (:func:`tests.slurm_cluster.clear_stale`: it slows every Snakemake start by 10 s). Under
    ``-n N`` the controller gives each worker ``cores // N`` threads per pool (set here,
    before the workers start, so their libraries read it when they load; a variable the
    user set is kept)."""
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        from tests import slurm_cluster

        for path in slurm_cluster.clear_stale():
            print(f"removed {path}, left by a SLURM test cluster that was never stopped")
    workers = getattr(config.option, "numprocesses", None)
    if not isinstance(workers, int) or workers < 1 or os.environ.get("PYTEST_XDIST_WORKER"):
        return
    per_worker = str(max(1, len(os.sched_getaffinity(0)) // workers))
    for name in THREAD_POOL_VARIABLES:
        os.environ.setdefault(name, per_worker)


# -- distribution over pytest-xdist workers (make test: -n 2 --no-loadscope-reorder) ---------

# Modules whose tests stand alone (each builds what it needs, or reads the session-wide
# finished run): each test is a work unit of its own, so the two workers share the module.
# Every other module is one work unit, so its module-scoped fixtures are built once.
SPLIT_MODULES = {
    "test_workflow.py",
    "test_secrets_network.py",
    "test_export_workflow.py",
    "test_shards.py",
    "test_sources.py",
}

# Modules that read the full-size ground-truth episodes (tests.helpers.generated_episode
# renders each once per process, ~12 CPU-s): one work unit, so that one worker renders them
# rather than both.
GROUND_TRUTH_MODULES = {
    "test_action.py",
    "test_arm_segmentation.py",
    "test_depth.py",
    "test_ego_motion.py",
    "test_hands_association.py",
    "test_inpaint.py",
    "test_synthetic_ground_truth.py",
}
GROUND_TRUTH_UNIT = "ground-truth episodes"

# The longest work units (as ``work_unit`` names them), longest first (docs/testing.md has
# the measured table): handed out first so that neither worker is left alone with a long
# unit at the end. The first two go to different workers; the finished run is built by
# whichever test asks for it first.
RUN_FIRST = [
    "tests/test_crash_safety.py",
    "tests/test_bad_inputs.py",
    "tests/test_versioning.py",
    "tests/test_slurm.py",
    # A run on the S3 test server cut mid-upload and rerun, DVC's S3 round trip (docs/storage.md):
    # it reads the reproduced repository only after its own runs.
    "tests/test_s3.py",
    # After versioning, which builds the DVC-reproduced repository it shares: handed out
    # next to it, it would wait on the build's lock while the core idles. (The SLURM test
    # reads that repository too, but only after its own two-minute run.)
    "tests/test_incremental.py",
    GROUND_TRUTH_UNIT,
    "tests/test_shards.py::test_sharded_run_equals_per_episode_run_and_reruns_nothing",
    "tests/test_workflow.py::test_path_b_runs_from_a_raw_video_to_the_composite",
    # The last module in collection order: left there, its minute of model runs (one unit)
    # could be all that one worker still has to run while the other has finished.
    "tests/test_workflow_models.py",
    "tests/test_secrets_network.py::test_the_api_key_is_sent_but_never_written_anywhere",
    "tests/test_workflow.py::test_a_video_without_hands_yields_no_episode_and_a_reason",
]


def work_unit(nodeid: str) -> str:
    """The xdist work unit of a test: its module (``tests/test_x.py``), the test itself in
    SPLIT_MODULES, or GROUND_TRUTH_UNIT for the modules that share the ground-truth episodes."""
    module = nodeid.split("::", 1)[0]
    name = module.rsplit("/", 1)[-1]
    if name in GROUND_TRUTH_MODULES:
        return GROUND_TRUTH_UNIT
    return nodeid if name in SPLIT_MODULES else module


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
