# Shared set-up: parameter validation, the enabled sources and their episodes, the
# morphologies, and the helpers rules use to expand targets and pick their params.
import json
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
# Path A sources list their episodes up front; Path B (raw video) sources list videos, and
# their episodes are known only once the segment checkpoint has run for each video.
PATH_A = {n: c for n, c in SOURCES.items() if not e2r_sources.is_path_b(c)}
PATH_B = {n: c for n, c in SOURCES.items() if e2r_sources.is_path_b(c)}
EPISODES = {name: e2r_sources.list_episodes(name, cfg) for name, cfg in PATH_A.items()}
VIDEOS = {name: e2r_sources.list_videos(name, cfg) for name, cfg in PATH_B.items()}
MIX_NAMES = [ratio["name"] for ratio in PARAMS["mix"]["ratios"]]
# The vlm keys an L3 audit reads (not sample_fps, which is A.2 segmentation's).
VLM_AUDIT_PARAMS = {k: v for k, v in PARAMS["vlm"].items() if k != "sample_fps"}


def _names(names):
    return "|".join(re.escape(name) for name in names) or "(?!)"


wildcard_constraints:
    source=_names(SOURCES),
    episode=r"[A-Za-z0-9][A-Za-z0-9._-]*",
    video=r"[A-Za-z0-9][A-Za-z0-9._-]*",
    morphology="|".join(re.escape(name) for name in MORPHOLOGIES) or "(?!)",


def path_b_episodes():
    """Episode ids of the Path B sources, from their segment checkpoints (call only inside
    an input function: it makes Snakemake run hands + segment first)."""
    out = {}
    for source, videos in VIDEOS.items():
        out[source] = []
        for video in videos:
            segments = checkpoints.segment_video.get(
                source=source, video=video
            ).output.segments
            with open(segments) as handle:
                out[source] += [s["episode"] for s in json.load(handle)["segments"]]
    return out


def code_files(*parts):
    """The package code a rule's step runs (``ego2robot/<part>``: a folder's ``.py`` files or
    one file), as inputs: editing it reruns the rule's jobs (Snakemake compares the recorded
    checksums, so a touch without a change does not). dvc.yaml lists the same folders.
    """
    from pathlib import Path

    files = []
    for part in parts:
        path = Path("ego2robot") / part
        files += (
            sorted(str(f) for f in path.rglob("*.py")) if path.is_dir() else [str(path)]
        )
    return files


def source_episodes(source):
    """Episode ids of one source (Path B: from its segment checkpoints)."""
    if source in PATH_B:
        return path_b_episodes()[source]
    return EPISODES[source]


def dataset_inputs(videos):
    """An input function for a per-dataset job (source × morphology): per episode, aligned
    lists of the episode folder, the render stage's frames.parquet and joints.npz, the L3
    audit record, and with ``videos`` the composited video."""

    def inputs(wildcards):
        s, m = wildcards.source, wildcards.morphology
        names = source_episodes(s)
        out = {
            "episodes": [f"data/episodes/{s}/{e}" for e in names],
            "frames": [f"data/robot/{s}/{e}/{m}/frames.parquet" for e in names],
            "joints": [f"data/robot/{s}/{e}/{m}/joints.npz" for e in names],
            "audits": [f"data/curate/{s}/{m}/l3/{e}.json" for e in names],
        }
        if videos:
            out["videos"] = [f"data/robot/{s}/{e}/{m}/composite.mp4" for e in names]
        return out

    return inputs


def report_inputs(wildcards):
    """Per episode of a dataset: what its report figures read."""
    s, m = wildcards.source, wildcards.morphology
    names = source_episodes(s)
    return {
        "episodes": [f"data/episodes/{s}/{e}" for e in names],
        "masks": [f"data/visual/{s}/{e}/masks.npz" for e in names],
        "inpaint": [f"data/visual/{s}/{e}/inpaint.npz" for e in names],
        "videos": [f"data/robot/{s}/{e}/{m}/composite.mp4" for e in names],
        "gripper": [f"data/action/{s}/{e}/gripper.parquet" for e in names],
        "base": [f"data/robot/{s}/{e}/{m}/base.json" for e in names],
        "report": f"data/curate/{s}/{m}/report.json",
    }


def episode_targets(pattern):
    """An input function: ``pattern`` formatted for every (source, episode) of the enabled
    sources, Path B episodes included."""

    def targets(wildcards):
        episodes = {**EPISODES, **path_b_episodes()}
        return [
            pattern.format(source=source, episode=episode)
            for source, names in episodes.items()
            for episode in names
        ]

    return targets


def episode_morphology_targets(pattern):
    """An input function: ``pattern`` formatted for every (source, episode, morphology)."""
    per_episode = episode_targets(pattern.replace("{morphology}", "{{morphology}}"))

    def targets(wildcards):
        return [
            target.replace("{morphology}", morphology)
            for morphology in MORPHOLOGIES
            for target in per_episode(wildcards)
        ]

    return targets


def video_input(wildcards):
    """The raw video file of a Path B job."""
    return str(
        e2r_sources.adapter("video").video_file(
            PATH_B[wildcards.source], wildcards.video
        )
    )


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
