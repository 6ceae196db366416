"""Snakemake glue for rule segment."""

from ego2robot.workflow import run_job, segment_job

run_job(snakemake, segment_job)  # noqa: F821 (snakemake is injected by script:)
