"""The workflow on a real SLURM cluster (single node, loopback) through the SLURM profile,
giving the same outputs as a local run of the same config."""

from __future__ import annotations

import pytest

from tests import slurm_cluster
from tests.helpers import REPRODUCED_CONFIG, assert_same_outputs, copy_repo, set_params, snakemake

WHY_NOT = slurm_cluster.missing()


@pytest.mark.slow
@pytest.mark.skipif(WHY_NOT is not None, reason=f"no SLURM cluster here: {WHY_NOT}")
def test_slurm_profile_runs_the_workflow_on_a_real_cluster(request, tmp_path):
    on_slurm = copy_repo(tmp_path / "slurm")
    set_params(on_slurm, REPRODUCED_CONFIG)
    cluster = slurm_cluster.start(tmp_path / "cluster")
    try:
        result = snakemake(on_slurm, "--profile", "workflow/profiles/slurm", env=cluster.env)
    finally:
        slurm_cluster.stop(cluster)
    assert "slurm" in result.stderr.lower() or "slurm" in result.stdout.lower()
    assert (on_slurm / "data/manifests/ego1_robot1.json").is_file()
    # The local run of the same configuration: the session's DVC-reproduced repository (each
    # stage a local Snakemake run through the default profile), asked for only now, so that
    # the other worker builds it meanwhile instead of this one waiting on its lock.
    local = request.getfixturevalue("reproduced_repo").pristine
    assert_same_outputs(local, on_slurm)
    assert not cluster.processes
