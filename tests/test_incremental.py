"""Incremental reruns, asserted from Snakemake's own record of the jobs it ran: one threshold
reruns exactly curation, export and the manifests (under ``dvc repro`` and plain Snakemake);
a code change under ``ego2robot/action/`` reruns action and what depends on it; a second
``dvc repro`` with nothing changed runs nothing."""

from __future__ import annotations

import time

import pytest
import yaml

from tests.helpers import dvc, edit_param, jobs_run, snakemake

DATASET = "source=synthetic, morphology=arx_l5"
EPISODE = "source=synthetic, episode=right-000"
EPISODE_ROBOT = "source=synthetic, episode=right-000, morphology=arx_l5"
# The curation's report figure follows the curation it draws.
CURATION_AND_EXPORT = {
    ("curate_dataset", DATASET),
    ("export_dataset", DATASET),
    ("manifests", ""),
    ("report_dataset", DATASET),
}


@pytest.mark.slow
def test_reruns_are_exactly_the_affected_jobs(reproduced_repo, tmp_path):
    # The first `dvc repro` of the small configuration ran every stage (made once per test
    # run, shared with tests/test_versioning.py); this test works on a copy of it.
    for stage in ("ingest", "action", "reach", "visual", "robot", "curate", "export", "manifests", "report"):
        assert f"Running stage '{stage}'" in reproduced_repo.first_repro
    repo = reproduced_repo.copy_to(tmp_path / "repo")
    assert (repo / "data/export/synthetic/arx_l5/meta/info.json").is_file()

    # Nothing changed: DVC skips every stage and Snakemake runs nothing.
    start = time.time()
    second = dvc(repo, "repro")
    assert "Running stage" not in second.stdout and jobs_run(repo, start) == set()

    # One curation threshold with plain Snakemake: exactly curation, export and the manifests.
    # (The robot covers 3–4 % of this small image: 0.04 removes its first frames.)
    edit_param(repo, "curation.l1.max_robot_mask_fraction", 0.035)
    start = time.time()
    snakemake(repo, "--cores", "2", "--workflow-profile", "workflow/profiles/default")
    assert jobs_run(repo, start) == CURATION_AND_EXPORT

    # The same kind of edit under dvc repro reruns the same jobs, and dvc.lock records it.
    # (It comes second: a `dvc repro` after it records the plain Snakemake run's edit too,
    # so the code change below starts from a dvc.lock that is up to date.)
    edit_param(repo, "curation.l1.max_robot_mask_fraction", 0.04)
    start = time.time()
    dvc(repo, "repro")
    assert jobs_run(repo, start) == CURATION_AND_EXPORT
    lock = yaml.safe_load((repo / "dvc.lock").read_text())
    assert lock["stages"]["curate"]["params"]["params.yaml"]["curation"]["l1"]["max_robot_mask_fraction"] == 0.04

    # A code change in the action stage: action and everything that reads its output.
    stage = repo / "ego2robot/action/stage.py"
    source = stage.read_text()
    old = "    tables.write_table(out_file, tables.gripper_table(align_episode(episode_dir, params)))"
    assert old in source
    stage.write_text(
        source.replace(
            old,
            "    trajectories = align_episode(episode_dir, params)\n"
            "    for t in trajectories:\n        t.width = 0.5 * t.width\n"
            "    tables.write_table(out_file, tables.gripper_table(trajectories))",
        )
    )
    start = time.time()
    dvc(repo, "repro")
    assert (
        jobs_run(repo, start)
        == {
            ("action_episode", EPISODE),
            ("depth_episode", EPISODE),
            ("base_episode", EPISODE_ROBOT),
            ("render_episode", EPISODE_ROBOT),
            ("audit_episode", "source=synthetic, morphology=arx_l5, episode=right-000"),
        }
        | CURATION_AND_EXPORT
    )

    start = time.time()
    third = dvc(repo, "repro")
    assert "Running stage" not in third.stdout and jobs_run(repo, start) == set()

    # Path B's adjacent-episode sources act through Path B's fill lists only: on this Path A
    # source, turning them on plans what a dry run planned before (plain Snakemake after
    # `dvc repro` still plans the manifests, whose input folder DVC touched), no fill.
    def planned() -> str:
        dry = snakemake(repo, "-n", "--cores", "2", "--workflow-profile", "workflow/profiles/default").stdout
        return dry.split("Job stats:")[1].split("\n\n")[0] if "Job stats:" in dry else ""

    before = planned()
    edit_param(repo, "inpaint.adjacent_episodes", True)
    assert planned() == before and "inpaint_episode" not in before, before
