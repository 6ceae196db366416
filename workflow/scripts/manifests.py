"""Snakemake glue for rule manifests."""

from ego2robot.workflow import manifests_job, run_job

run_job(snakemake, manifests_job)  # noqa: F821 (snakemake is injected by script:)
