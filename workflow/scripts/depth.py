"""Snakemake glue for rule depth_episode."""

from ego2robot.workflow import depth_job, run_job

run_job(snakemake, depth_job)  # noqa: F821 (snakemake is injected by script:)
