"""Throw-away copies of the repository for measuring the workflow: copy, configure, run.

The benchmarks that judge whole runs (``benchmarks/real_visual.py``, ``path_b.py``,
``egodex_truth.py``, ``egodex_removal.py``, ``dag.py``, ``throughput.py``) and the workflow
tests run Snakemake in a copy of the working tree, never in it. This module makes that copy
(:func:`copy_repo`), changes its ``params.yaml`` (:func:`set_params`, :func:`parse_overrides`
for a command line's ``--set KEY=VALUE``), runs it (:func:`run_snakemake`) and names the
real recordings they read (:data:`SHARED_DATA`). Unlike the rest of
:mod:`ego2robot.evaluation` it reads and writes files and starts processes.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import yaml

from ego2robot import config

REPO = config.REPO_ROOT

# Real recordings: ../shared/data beside the repository, or wherever EGO2ROBOT_SHARED_DATA
# points; not shipped (the tests that need them skip without them).
SHARED_DATA = Path(os.environ.get("EGO2ROBOT_SHARED_DATA", REPO.parent / "shared" / "data"))
REAL_CLIPS = [SHARED_DATA / "ego_kitchen_grill.mp4", SHARED_DATA / "human_hand_video.mp4"]

# A demo small enough for tests: one short, low-resolution episode per hand configuration.
SMALL_SYNTHETIC = {"episodes": {"right": 1, "left": 0, "bimanual": 0}, "width": 160, "height": 120, "duration_s": 1.0}

# The configuration of the one finished workflow the whole test run shares (the
# ``finished_run`` fixture in tests/conftest.py): a one-hand and a two-hand episode (both
# hands appear) and two morphologies (one single-arm, one bimanual) at low resolution, so
# each stage's code path runs, in a minute or two instead of the full demo's ten. Tests that
# compare another run against it (determinism, kill-and-resume, SLURM, shards) build that run
# with ``tests.helpers.shared_config_repo`` so both have exactly this configuration.
SHARED_RUN = {
    "sources": {
        "synthetic": {**SMALL_SYNTHETIC, "episodes": {"right": 1, "left": 0, "bimanual": 1}, "duration_s": 2.0}
    },
    "robots": {"use": ["viperx", "aloha_agilex"]},
}

# Every workflow a test runs fills with a third of the shipped source budget and without the
# flow refinement: the fill took a sixth of a test workflow's CPU time at the shipped 48
# sources, the refinement a third of what was left (the shared run's bimanual episode:
# 2.15 CPU-s with it, 1.35 without; benchmarks/workflow_test_fill.py), and no workflow test
# reads the fill's quality (tests/test_inpaint.py runs the shipped settings and the
# refinement on its own fixtures).
TEST_INPAINT = {"inpaint": {"settings": {"builtin": {"max_sources": 16, "near_sources": 8, "flow_refine": False}}}}

# ...and exports episodes down to 0.5 s: the test configurations' 1-s episodes are 9 frames at
# the synthetic source's 9 exported fps, under the shipped 1.7-s floor (export.min_episode_s,
# 16 frames), which would leave every small export empty. The floor itself is tested in
# tests/test_export_units.py and against the shared run's stretches in tests/test_export_workflow.py.
TEST_EXPORT = {"export": {"min_episode_s": 0.5}}


def workflow_env() -> dict[str, str]:
    """The environment for a workflow subprocess: this interpreter's tools first on PATH,
    MUJOCO_GL = egl unless set."""
    out = dict(os.environ)
    out["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{out.get('PATH', '')}"
    out.setdefault("MUJOCO_GL", "egl")
    return out


def copy_tree_files(dest: Path) -> None:
    """Copy the files git tracks or would track (not ignored) into ``dest``, over what is
    there, leaving out local runs' outputs."""
    listing = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        cwd=REPO,
        check=True,
        capture_output=True,
        text=True,
    ).stdout.split("\0")
    for name in filter(None, listing):
        if name.split("/")[0] in ("data", "logs") and not name.startswith("data/raw/"):  # outputs of local runs
            continue
        src = REPO / name
        if src.is_file():
            target = dest / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, target)


def git(repo: Path, *args: str) -> str:
    """Run Git in ``repo`` (as a throw-away committer); its stdout."""
    return subprocess.run(
        ["git", "-c", "user.name=t", "-c", "user.email=t@t", *args],
        cwd=repo,
        check=True,
        capture_output=True,
        text=True,
    ).stdout


def copy_repo(dest: Path, shipped: bool = False) -> Path:
    """Copy the files git tracks or would track (not ignored) into ``dest``, with
    ``TEST_INPAINT`` and ``TEST_EXPORT`` set in its ``params.yaml`` unless ``shipped`` (the benchmarks measure the
    settings ``params.yaml`` ships); git-init it."""
    copy_tree_files(dest)
    if not shipped:
        set_params(dest, TEST_INPAINT)
        set_params(dest, TEST_EXPORT)
    for args in (["init", "-q"], ["add", "-A"], ["commit", "-qm", "copy"]):
        git(dest, *args)
    return dest


def set_params(repo: Path, updates: dict) -> None:
    """Deep-merge ``updates`` into ``repo/params.yaml`` (comments are not kept)."""
    path = repo / "params.yaml"
    params = yaml.safe_load(path.read_text())

    def merge(into: dict, new: dict) -> None:
        for key, value in new.items():
            if isinstance(value, dict) and isinstance(into.get(key), dict):
                merge(into[key], value)
            else:
                into[key] = value

    merge(params, updates)
    path.write_text(yaml.safe_dump(params, sort_keys=False))


def parse_overrides(pairs: list[str]) -> dict:
    """``--set`` pairs (``masks.segmenter=sam3``: OmegaConf's dot-list syntax, values parsed
    as YAML) as one nested dict."""
    from omegaconf import OmegaConf

    return OmegaConf.to_container(OmegaConf.from_dotlist(pairs)) if pairs else {}


def describe_tree() -> str:
    """``the working tree at <short HEAD> with <n> uncommitted tracked files``: what a copy
    made now holds."""
    head = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True
    ).stdout.strip()
    dirty = subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO, capture_output=True, text=True
    ).stdout.splitlines()
    return f"the working tree at {head} with {len(dirty)} uncommitted tracked files"


def run_snakemake(
    repo: Path, targets: list[str], cores: int, log_name: str, label: str | None = None, tail_lines: int = 40
) -> bool:
    """``snakemake --keep-going <targets>`` in ``repo`` with the default workflow profile;
    its output saved to ``repo/logs/<log_name>``, a ``# snakemake <label>: exit …, wall …``
    line printed (``label``: the targets), and on failure the last ``tail_lines`` of its
    output as ``#`` lines. Whether every job succeeded (the files written are still there
    to measure)."""
    start = time.perf_counter()
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "snakemake",
            "--cores",
            str(cores),
            "--keep-going",
            "--workflow-profile",
            "workflow/profiles/default",
            *targets,
        ],
        cwd=repo,
        env=workflow_env(),
        capture_output=True,
        text=True,
    )
    (repo / "logs").mkdir(exist_ok=True)
    (repo / "logs" / log_name).write_text(result.stdout + result.stderr)
    shown = " ".join(targets) if label is None else label
    print(
        f"# snakemake{' ' if shown else ''}{shown}: exit {result.returncode}, wall {time.perf_counter() - start:.0f} s on {cores} cores",
        flush=True,
    )
    if result.returncode != 0:
        print("# snakemake failed; the tail of its output:", flush=True)
        for line in (result.stdout + result.stderr).splitlines()[-tail_lines:]:
            print(f"#   {line}")
    return result.returncode == 0


def video_source_repo(
    work: Path, videos: list[Path], max_duration_s: float | None, robots: list[str], source: str = "my_videos"
) -> Path:
    """A copy of the repository in ``work/repo`` (shipped settings) whose only source is the
    video source ``source`` over ``work/videos``, a folder of symlinks to ``videos``, cut at
    ``max_duration_s``, with ``robots.use`` = ``robots``."""
    folder = work / "videos"
    folder.mkdir(parents=True)
    for path in videos:
        (folder / path.name).symlink_to(path.resolve())
    repo = copy_repo(work / "repo", shipped=True)
    set_params(
        repo,
        {
            "sources": {
                "synthetic": {"enabled": False},
                source: {"enabled": True, "path": str(folder), "max_duration_s": max_duration_s},
            },
            "robots": {"use": robots},
        },
    )
    return repo


def first_morphology(repo: Path) -> str:
    """The first morphology of the run in ``repo`` (its ``params.yaml``, read as it is: the
    schema here may have moved on since that run)."""
    return config.morphologies(yaml.safe_load((repo / "params.yaml").read_text()))[0]
