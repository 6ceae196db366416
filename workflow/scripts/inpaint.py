"""Snakemake glue for rule inpaint_episode."""

from ego2robot.workflow import inpaint_job, run_job

run_job(snakemake, inpaint_job)  # noqa: F821 (snakemake is injected by script:)
