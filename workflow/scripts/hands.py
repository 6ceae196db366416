"""Snakemake glue for rule hands."""

from ego2robot.workflow import hands_job, run_job

run_job(snakemake, hands_job)  # noqa: F821 (snakemake is injected by script:)
