"""Snakemake glue for rule export_dataset."""

from ego2robot.workflow import export_job, run_job

run_job(snakemake, export_job)  # noqa: F821 (snakemake is injected by script:)
