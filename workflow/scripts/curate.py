"""Snakemake glue for rule curate_dataset."""

from ego2robot.workflow import curate_job, run_job

run_job(snakemake, curate_job)  # noqa: F821 (snakemake is injected by script:)
