"""Data versioning with DVC: what a DVC stage adds after its Snakemake run.

- :mod:`~ego2robot.versioning.records` carries Snakemake's per-output records inside the
  DVC-tracked folders, so a fresh clone or an experiment's temporary workspace that only
  has DVC-restored files knows what made them (nothing reruns because files were restored;
  a changed threshold still reruns exactly its jobs).
- :mod:`~ego2robot.versioning.metrics` turns a stage's outputs into the small JSON metrics
  and CSV plots ``dvc metrics`` / ``dvc plots`` / ``dvc exp show`` compare.
"""
