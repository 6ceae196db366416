"""Snakemake glue for rule report_dataset."""

from ego2robot.workflow import report_job, run_job

run_job(snakemake, report_job)  # noqa: F821 (snakemake is injected by script:)
