"""Snakemake glue for rule masks_episode."""

from ego2robot.workflow import masks_job, run_job

run_job(snakemake, masks_job)  # noqa: F821 (snakemake is injected by script:)
