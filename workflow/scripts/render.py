"""Snakemake glue for rule render_episode."""

from ego2robot.workflow import render_job, run_job

run_job(snakemake, render_job)  # noqa: F821 (snakemake is injected by script:)
