"""Snakemake glue for rule episode_from_segment."""

from ego2robot.workflow import episode_from_segment_job, run_job

run_job(snakemake, episode_from_segment_job)  # noqa: F821 (snakemake is injected by script:)
