"""Snakemake report figures (``snakemake --report``)."""
