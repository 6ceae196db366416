# Shared set-up: parameter validation, the enabled sources and their episodes, the
# morphologies, and the helpers rules use to expand targets and pick their params.
import re

from snakemake.utils import min_version, validate

from ego2robot import config as e2r_config
from ego2robot import sources as e2r_sources

min_version("9.0")

# Our validator first: its message is one line naming the dotted key.
PARAMS = e2r_config.resolve(config)
validate(config, schema="../schemas/params.schema.yaml")

SOURCES = e2r_config.enabled_sources(PARAMS)
MORPHOLOGIES = e2r_config.morphologies(PARAMS)
EPISODES = {name: e2r_sources.list_episodes(name, cfg) for name, cfg in SOURCES.items()}


wildcard_constraints:
    source="|".join(re.escape(name) for name in SOURCES) or "(?!)",
    episode=r"[A-Za-z0-9][A-Za-z0-9._-]*",
    morphology="|".join(re.escape(name) for name in MORPHOLOGIES) or "(?!)",


def episode_targets(pattern):
    """``pattern`` formatted for every (source, episode) of the enabled sources."""
    return [
        pattern.format(source=source, episode=episode)
        for source, episodes in EPISODES.items()
        for episode in episodes
    ]


def episode_morphology_targets(pattern):
    """``pattern`` formatted for every (source, episode, morphology)."""
    return [
        target.replace("{morphology}", morphology)
        for morphology in MORPHOLOGIES
        for target in episode_targets(pattern.replace("{morphology}", "{{morphology}}"))
    ]


def source_params(wildcards):
    """The params.yaml entry of the job's source (its params trigger reruns)."""
    return PARAMS["sources"][wildcards.source]


def episode_mem_mb(copies, base_mb=1000):
    """Memory of a job that holds ``copies`` copies of the decoded episode video (MB), from
    its episode.json; before the episode exists (dry runs), ``base_mb`` + 2 GB."""

    def mem_mb(wildcards, input):
        import json
        from pathlib import Path

        meta_file = Path(input.episode) / "episode.json"
        if not meta_file.is_file():
            return base_mb + 2000
        meta = json.loads(meta_file.read_text())
        frame_mb = meta["width"] * meta["height"] * 3 / 1e6
        return int(base_mb + copies * meta["num_frames"] * frame_mb)

    return mem_mb
