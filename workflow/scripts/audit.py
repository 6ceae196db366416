"""Snakemake glue for rule audit_episode."""

from ego2robot.workflow import audit_job, run_job

run_job(snakemake, audit_job)  # noqa: F821 (snakemake is injected by script:)
