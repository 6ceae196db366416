"""The shard knob (params.yaml ``workflow.episodes_per_job``): the same outputs whether each
job is one episode or a shard of episodes, shard jobs that a rerun leaves alone, and a plan
whose size falls with the shard size."""

from __future__ import annotations

import re
import time

import pytest

from ego2robot.workflow import shard_episodes
from tests.helpers import (
    SHARED_RUN,
    assert_same_outputs,
    copy_repo,
    jobs_run,
    set_params,
    shared_config_repo,
    snakemake,
)

# The shared run's two episodes in shards of three: one short shard holding both (full and
# short shards are planned alike: test_plan_has_one_job_per_shard cuts 7 into 3, 3, 1).
assert sum(SHARED_RUN["sources"]["synthetic"]["episodes"].values()) == 2


def test_shards_are_consecutive_runs_of_the_listing():
    shards = shard_episodes([f"e{i}" for i in range(5)], 2)
    assert shards == {"shard-00000": ["e0", "e1"], "shard-00001": ["e2", "e3"], "shard-00002": ["e4"]}
    assert shard_episodes(["a", "b"], 1) == {"shard-00000": ["a"], "shard-00001": ["b"]}
    with pytest.raises(ValueError, match="episodes_per_job must be >= 1, got 0"):
        shard_episodes(["a"], 0)


def _planned(repo, episodes_per_job: int) -> dict[str, int]:
    set_params(repo, {"workflow": {"episodes_per_job": episodes_per_job}})
    out = snakemake(repo, "-n", "--cores", "1", "--quiet", "rules").stdout
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\w+)\s+(\d+)$", out, re.M)}


def test_plan_has_one_job_per_shard(tmp_path):
    repo = copy_repo(tmp_path / "repo")
    set_params(
        repo,
        {
            "sources": {"synthetic": {"episodes": {"right": 5, "left": 2, "bimanual": 0}}},
            "robots": {"use": ["viperx", "aloha_agilex"]},
        },
    )
    per_episode, per_shard = _planned(repo, 1), _planned(repo, 3)
    for rule in ("ingest_episode", "action_episode", "masks_episode", "inpaint_episode", "depth_episode"):
        assert (per_episode[rule], per_shard[rule]) == (7, 3), rule  # 7 episodes → shards of 3, 3, 1
    for rule in ("base_episode", "render_episode", "audit_episode"):
        assert (per_episode[rule], per_shard[rule]) == (14, 6), rule
    for rule in ("curate_dataset", "export_dataset", "report_dataset", "manifests", "reach_map"):
        assert per_episode[rule] == per_shard[rule], rule


@pytest.mark.slow
def test_sharded_run_equals_per_episode_run_and_reruns_nothing(finished_run, tmp_path):
    per_episode = finished_run.repo  # one job per episode, the same configuration
    sharded = shared_config_repo(tmp_path / "sharded", {"workflow": {"episodes_per_job": 3}})
    snakemake(sharded, "--cores", "2")
    markers = sorted(p.relative_to(sharded) for p in (sharded / "data").rglob("_shards/**/*.json"))
    assert len(markers) == (1 + 1 + 3) + 2 * 3  # ingest, action, visual ×3; base, render, audit × 2 robots
    assert not (per_episode / "data" / "episodes" / "_shards").exists()
    assert_same_outputs(per_episode, sharded)

    again = snakemake(sharded, "-n", "--cores", "1")
    assert "Nothing to be done" in again.stdout + again.stderr
    # A threshold of the action stage reruns its shard and what depends on it.
    set_params(sharded, {"action": {"smoothing": {"slerp_sigma_frames": 8.0}}})
    since = time.time()
    snakemake(sharded, "--cores", "2")
    jobs = jobs_run(sharded, since)
    assert ("action_episode", "source=synthetic, shard=shard-00000") in jobs
    assert {"depth_episode", "base_episode", "render_episode", "curate_dataset", "export_dataset"} <= {
        r for r, _ in jobs
    }
    assert {"ingest_episode", "masks_episode", "inpaint_episode", "reach_map"}.isdisjoint(r for r, _ in jobs)


def test_adjacent_episodes_are_the_cuts_that_meet_end_to_start():
    from ego2robot.workflow import adjacent_episodes

    cuts = [(0, 50), (50, 90), (90, 140), (150, 200), (200, 260), (260, 300)]
    segments = [{"episode": f"v-{k}", "start_frame": a, "end_frame": b} for k, (a, b) in enumerate(cuts)]
    segments = segments[::-1]  # the checkpoint's order is not relied on
    assert adjacent_episodes(segments, "v-1", 90) == {"before": ["v-0"], "after": ["v-2"]}  # v-3 after a gap
    assert adjacent_episodes(segments, "v-4", 30) == {"before": ["v-3"], "after": ["v-5"]}
    assert adjacent_episodes(segments, "v-4", 60) == {"before": ["v-3"], "after": ["v-5"]}  # v-2 beyond the gap
    assert adjacent_episodes(segments, "v-5", 100) == {"before": ["v-4", "v-3"], "after": []}  # nearest first
    assert adjacent_episodes(segments, "v-5", 0) == {"before": [], "after": []}
    assert adjacent_episodes(segments, "missing", 90) == {"before": [], "after": []}
