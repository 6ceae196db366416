"""The workflow on a real SLURM cluster (single node, loopback) through the SLURM profile,
giving the same outputs as a local run of the same config."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from ego2robot.io import video
from tests import slurm_cluster
from tests.helpers import SMALL_SYNTHETIC, copy_repo, set_params, snakemake

WHY_NOT = slurm_cluster.missing()
SMALL = {"sources": {"synthetic": {**SMALL_SYNTHETIC, "duration_s": 2.0}}, "robots": {"use": ["viperx", "aloha_agilex"]}}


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


def _same_outputs(a, b) -> None:
    names = _tables(a)
    assert names and names == _tables(b)
    for name in names:
        assert _same_table(pq.read_table(a / name), pq.read_table(b / name)), name
    for name in sorted(p.relative_to(a) for p in (a / "data").rglob("*.json")):
        assert json.loads((a / name).read_text()) == json.loads((b / name).read_text()), name
    videos = sorted(p.relative_to(a) for p in (a / "data").rglob("*.mp4"))
    assert videos
    for name in videos:
        assert np.array_equal(video.read_frames(a / name), video.read_frames(b / name)), name


@pytest.mark.slow
@pytest.mark.skipif(WHY_NOT is not None, reason=f"no SLURM cluster here: {WHY_NOT}")
def test_slurm_profile_runs_the_workflow_on_a_real_cluster(tmp_path):
    local = copy_repo(tmp_path / "local")
    on_slurm = copy_repo(tmp_path / "slurm")
    for repo in (local, on_slurm):
        set_params(repo, SMALL)
    snakemake(local, "--cores", "2", "--workflow-profile", "workflow/profiles/default")
    cluster = slurm_cluster.start(tmp_path / "cluster")
    try:
        result = snakemake(on_slurm, "--profile", "workflow/profiles/slurm", env=cluster.env)
    finally:
        slurm_cluster.stop(cluster)
    assert "slurm" in result.stderr.lower() or "slurm" in result.stdout.lower()
    assert (on_slurm / "data/manifests/ego1_robot1.json").is_file()
    _same_outputs(local, on_slurm)
    assert not cluster.processes
