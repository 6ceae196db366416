# Shared set-up: parameter validation, the enabled sources and their episodes, the
# morphologies, and the helpers rules use to expand targets and pick their params.
import json
import os
import re
import sys

from snakemake.utils import min_version, validate

from ego2robot import config as e2r_config
from ego2robot import errors as e2r_errors
from ego2robot import sources as e2r_sources
from ego2robot import storage as e2r_storage
from ego2robot import workflow as e2r_workflow
from ego2robot.versioning import code_inputs as e2r_code_inputs
from ego2robot.versioning import records as e2r_records

min_version("9.0")

# Our validator first: its message is one line naming the dotted key.
PARAMS = e2r_config.resolve(config)
validate(config, schema="../schemas/params.schema.yaml")

# Outputs DVC restored (a fresh clone after `dvc pull`, a queued experiment's workspace) get
# back the Snakemake records their stage exported, so they count as up to date and a changed
# threshold still reruns exactly its jobs (docs/versioning.md).
if workflow.is_main_process:
    e2r_records.import_records(
        [d for dirs in e2r_records.stage_out_dirs().values() for d in dirs]
    )

# Object storage (docs/storage.md): with a default storage provider (workflow/profiles/s3,
# workflow/profiles/kubernetes) every path a rule names lives under the prefix in the bucket
# and the jobs read and write local copies under STORAGE_ROOT. Before anything is planned,
# one request checks that the bucket is there and the credentials are accepted, so either
# fault is one line naming the bucket (the S3 plugin would otherwise print a traceback, or
# create a missing bucket on the first upload).
STORAGE_PREFIX = None
STORAGE_ROOT = None
if getattr(workflow.storage_settings, "default_storage_provider", None):
    if not workflow.storage_settings.default_storage_prefix:
        raise e2r_errors.StorageError(
            workflow.storage_settings.default_storage_provider,
            "no --default-storage-prefix: name the bucket and folder, e.g. s3://my-bucket/ego2robot",
        )
    STORAGE_PREFIX = workflow.storage_settings.default_storage_prefix.rstrip("/")
    _provider = workflow.storage_registry.default_storage_provider
    _probe = _provider.object(f"{STORAGE_PREFIX}/x")
    STORAGE_ROOT = str(_probe.local_path().parent)
    os.environ[e2r_storage.ROOT_ENV] = STORAGE_ROOT
    if PARAMS["workflow"]["episodes_per_job"] > 1:
        raise e2r_errors.ConfigError(
            "workflow.episodes_per_job",
            "must be 1 with a default storage provider: a shard job's per-episode files are "
            "not its declared outputs, so Snakemake would not move them (docs/storage.md)",
        )
    if workflow.is_main_process:
        # a failed upload or download: one line naming the object when Snakemake exits
        e2r_storage.install_transfer_summary()
        # an upload cut short (a folder half in the bucket) is removed at the next start
        e2r_storage.journal_uploads(type(_probe))
    if workflow.is_main_process and hasattr(_provider, "s3c"):
        e2r_storage.check_s3_bucket(
            _provider.s3c.meta.client,
            STORAGE_PREFIX,
            _provider.settings.endpoint_url,
        )
        if e2r_storage.is_dry_run(sys.argv):
            for _entry, _query in e2r_storage.cut_uploads(STORAGE_PREFIX):
                print(
                    f"storage {_query}: cut off mid-upload earlier; a run removes it and reruns its job"
                )
        else:
            for _line in e2r_storage.remove_cut_uploads(
                _provider.s3c.meta.client, STORAGE_PREFIX
            ):
                print(_line)

SOURCES = e2r_config.enabled_sources(PARAMS)
MORPHOLOGIES = e2r_config.morphologies(PARAMS)
# Path A sources list their episodes up front; Path B (raw video) sources list videos, and
# their episodes are known only once the segment checkpoint has run for each video.
PATH_A = {n: c for n, c in SOURCES.items() if not e2r_sources.is_path_b(c)}
PATH_B = {n: c for n, c in SOURCES.items() if e2r_sources.is_path_b(c)}
EPISODES = {name: e2r_sources.list_episodes(name, cfg) for name, cfg in PATH_A.items()}
VIDEOS = {name: e2r_sources.list_videos(name, cfg) for name, cfg in PATH_B.items()}
MIX_NAMES = [ratio["name"] for ratio in PARAMS["mix"]["ratios"]]
# The job unit (params.yaml workflow.episodes_per_job): 1 = one job per episode, whose
# outputs are the episode's own files; N > 1 = one job per shard of N episodes of a Path A
# source (Path B episodes stay one per shard), whose output is the shard's marker file.
EPISODES_PER_JOB = PARAMS["workflow"]["episodes_per_job"]
SHARDED = EPISODES_PER_JOB > 1
SHARDS = {
    name: e2r_workflow.shard_episodes(names, EPISODES_PER_JOB)
    for name, names in EPISODES.items()
}
# The vlm keys an L3 audit reads (not sample_fps, which is A.2 segmentation's).
VLM_AUDIT_PARAMS = {k: v for k, v in PARAMS["vlm"].items() if k != "sample_fps"}


def _names(names):
    return "|".join(re.escape(name) for name in names) or "(?!)"


wildcard_constraints:
    source=_names(SOURCES),
    episode=r"[A-Za-z0-9][A-Za-z0-9._-]*",
    video=r"[A-Za-z0-9][A-Za-z0-9._-]*",
    morphology="|".join(re.escape(name) for name in MORPHOLOGIES) or "(?!)",
    shard=r"[A-Za-z0-9][A-Za-z0-9._-]*",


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
            out[source] += [
                s["episode"] for s in _checkpoint_json(segments)["segments"]
            ]
    return out


def _checkpoint_json(output):
    """A checkpoint's JSON output. With a default storage provider the path is the local copy
    (.snakemake/storage/...), which a host that did not run the checkpoint (a fresh submit
    host, a Kubernetes pod) lacks: it is retrieved from the bucket first."""
    if getattr(output, "is_storage", False) and not os.path.exists(output):
        # the plugin's own download (input functions run inside Snakemake's event loop, so
        # not its async retrieval)
        stored = output.storage_object
        stored.local_path().parent.mkdir(parents=True, exist_ok=True)
        stored.retrieve_object()
    with open(output) as handle:
        return json.load(handle)


def _path_b_segments(source, episode):
    """The segment list of the video a Path B episode was cut from (its checkpoint): one
    file read, not every video's, since episodes are named ``{video}-{k}``."""
    video = episode.rsplit("-", 1)[0]
    if video not in VIDEOS[source]:
        return []
    segments = checkpoints.segment_video.get(source=source, video=video).output.segments
    return _checkpoint_json(segments)["segments"]


def _adjacent(wildcards):
    """{"before": [...], "after": [...]}: the episodes whose frames the job's inpainter also
    copies from (Path B with ``inpaint.adjacent_episodes``; else none)."""
    source = wildcards.source
    episode = wildcards.get("episode") or wildcards.get("shard")
    if source not in PATH_B or not PARAMS["inpaint"]["adjacent_episodes"]:
        return {"before": [], "after": []}
    return e2r_workflow.adjacent_episodes(
        _path_b_segments(source, episode), episode, INPAINT_CONTEXT
    )


def adjacent_inputs(wildcards):
    """Input function (unpack it): the adjacent episodes' folders and masks, so an inpaint
    job runs after their masks and reruns when they change (shard mode: their markers).
    """
    names = [e for side in _adjacent(wildcards).values() for e in side]
    source = wildcards.source
    masks = [
        (
            MASKS_UNIT.marker.format(source=source, shard=e)
            if SHARDED
            else _format(MASKS, source, e)
        )
        for e in names
    ]
    return {
        "adjacent_episodes": [_format(EPISODE_DIR, source, e) for e in names],
        "adjacent_masks": masks,
    }


def job_path(path):
    """Where a job finds ``path`` (a file it declares as an input) when a param names it: the
    path itself, or with a default storage provider its local copy under STORAGE_ROOT (what
    Snakemake retrieves the declared inputs to)."""
    return os.path.join(STORAGE_ROOT, path) if STORAGE_ROOT else path


def adjacent_params(wildcards):
    """The ``adjacent`` param of an inpaint job: per side, nearest first, each adjacent
    episode's folder and masks file (``ego2robot.visual.removal.stage.run_inpaint``)."""
    source = wildcards.source
    return {
        side: [
            {
                "episode": job_path(_format(EPISODE_DIR, source, e)),
                "masks": job_path(_format(MASKS, source, e)),
            }
            for e in names
        ]
        for side, names in _adjacent(wildcards).items()
    }


def code_files(script):
    """The package code a rule's ``script:`` (``workflow/scripts/<script>.py``) runs, as
    inputs: editing one of those files reruns the rule's jobs (Snakemake compares the
    recorded checksums, so a touch without a change does not). Computed from the imports
    (``ego2robot.versioning.code_inputs``); dvc.yaml lists the same files (``make dvc-yaml``).
    """
    from pathlib import Path

    return repo_files(
        e2r_code_inputs.script_code_inputs(
            Path("."), Path("workflow/scripts") / f"{script}.py"
        )
    )


def repo_files(paths):
    """Files that ship with the repository (package code, robot models, the gallery image):
    ``local()``, so that with a default storage provider (``workflow/profiles/s3``,
    docs/storage.md) they are read from the working tree (on Kubernetes: the sources Snakemake
    deploys into each pod) rather than looked for in the bucket."""
    return local(paths)


# Per-episode files: the contract between the stages (docs/data-format.md).
EPISODE_DIR = "data/episodes/{source}/{episode}"
GRIPPER = "data/action/{source}/{episode}/gripper.parquet"
MASKS = "data/visual/{source}/{episode}/masks.npz"
INPAINT = "data/visual/{source}/{episode}/inpaint.npz"
DEPTH = "data/visual/{source}/{episode}/depth.npz"
BASE = "data/robot/{source}/{episode}/{morphology}/base.json"
COMPOSITE = "data/robot/{source}/{episode}/{morphology}/composite.mp4"
JOINTS = "data/robot/{source}/{episode}/{morphology}/joints.npz"
FRAMES = "data/robot/{source}/{episode}/{morphology}/frames.parquet"
AUDIT = "data/curate/{source}/{morphology}/l3/{episode}.json"


def source_episodes(source):
    """Episode ids of one source (Path B: from its segment checkpoints)."""
    if source in PATH_B:
        return path_b_episodes()[source]
    return EPISODES[source]


def source_shards(source):
    """Shard ids of one source: its shards of ``EPISODES_PER_JOB`` episodes (Path A) or its
    episode ids (Path B, one episode per shard)."""
    if source in PATH_B:
        return path_b_episodes()[source]
    return list(SHARDS[source])


def shard_members(source, shard):
    """The episode ids of one shard."""
    return [shard] if source in PATH_B else SHARDS[source][shard]


_PRODUCERS = {}  # per-episode file pattern → the JobUnit whose jobs write it


class JobUnit:
    """What one per-episode rule's jobs are: one episode, or one shard of episodes.

    Built from the rule's per-episode ``inputs`` and ``outputs`` patterns (``{source}``,
    ``{episode}``, and ``{morphology}`` for per-morphology stages). With one episode per job,
    ``inputs``/``outputs``/``path()`` return the patterns as they are and ``params`` is
    empty: the rule is the plain per-episode rule. With shards, the rule's wildcard is
    ``{shard}``; its output is the shard's marker (``data/<folder>/_shards/...``, written
    last, listing the episodes and the checksums of their files); an input written by
    another unit's jobs becomes that unit's marker of the same shard; and ``params.unit``
    carries the episode ids and the patterns, from which ``ego2robot.workflow.run_job``
    runs the same step once per episode.
    """

    def __init__(self, stage, folder, inputs, outputs, sources=None):
        self.stage = stage
        # The sources whose episodes these jobs write (None = all).
        self.sources = sources
        self.episode_inputs = {k: v for k, v in inputs.items() if "{episode}" in v}
        self.other_inputs = {k: v for k, v in inputs.items() if "{episode}" not in v}
        self.episode_outputs = outputs
        per_morphology = any("{morphology}" in v for v in outputs.values())
        shard = "{shard}/{morphology}" if per_morphology else "{shard}"
        self.marker = f"data/{folder}/_shards/{{source}}/{shard}/{stage}.json"
        for pattern in outputs.values():
            _PRODUCERS[str(pattern)] = self

    def writes_for(self, source):
        return self.sources is None or source in self.sources

    def path(self, pattern):
        """A log or benchmark path of the job."""
        return pattern.replace("{episode}", "{shard}") if SHARDED else pattern

    @property
    def inputs(self):
        if not SHARDED:
            return {**self.other_inputs, **self.episode_inputs}
        return {
            **self.other_inputs,
            **{k: _shard_input(v) for k, v in self.episode_inputs.items()},
        }

    @property
    def outputs(self):
        return {"shard": self.marker} if SHARDED else self.episode_outputs

    @property
    def params(self):
        if not SHARDED:
            return {}
        inputs = {k: str(v) for k, v in self.episode_inputs.items()}
        outputs = {k: str(v) for k, v in self.episode_outputs.items()}

        def unit(wildcards):
            episodes = shard_members(wildcards.source, wildcards.shard)
            return {"episodes": episodes, "inputs": inputs, "outputs": outputs}

        return {"unit": unit}


def _format(pattern, source, episode, morphology=None):
    return str(pattern).format(source=source, episode=episode, morphology=morphology)


def _shard_input(pattern):
    """Shard mode: an input function for the file ``pattern`` names (its producer's marker
    of the job's shard, or the episode's own file where no unit job writes it)."""
    producer = _PRODUCERS[str(pattern)]

    def shard_input(wildcards):
        morphology = wildcards.get("morphology")
        if producer.writes_for(wildcards.source):
            return producer.marker.format(
                source=wildcards.source, shard=wildcards.shard, morphology=morphology
            )
        return _format(pattern, wildcards.source, wildcards.shard, morphology)

    return shard_input


def _unit_targets(pattern, source, morphology=None):
    """``pattern`` for every episode of ``source`` (shard mode: the producers' markers)."""
    if not SHARDED:
        return [
            _format(pattern, source, e, morphology) for e in source_episodes(source)
        ]
    producer = _PRODUCERS[str(pattern)]
    if not producer.writes_for(source):
        return [
            _format(pattern, source, e, morphology) for e in source_episodes(source)
        ]
    marker = producer.marker
    return [
        marker.format(source=source, shard=shard, morphology=morphology)
        for shard in source_shards(source)
    ]


def dataset_unit(**patterns):
    """Inputs and params of a per-dataset job (source × morphology) over the per-episode
    files ``patterns`` name: one input list per name, aligned by episode (shard mode: the
    markers of every shard as inputs, and ``params.dataset_unit`` with the episode ids and
    the patterns, from which ``ego2robot.workflow.run_job`` rebuilds the lists)."""

    def inputs(wildcards):
        s, m = wildcards.source, wildcards.morphology
        if not SHARDED:
            return {name: _unit_targets(p, s, m) for name, p in patterns.items()}
        markers = []
        for p in patterns.values():
            markers += [t for t in _unit_targets(p, s, m) if t not in markers]
        return {"shards": markers}

    def params(wildcards):
        return {"episodes": source_episodes(wildcards.source), "patterns": patterns}

    return inputs, ({"dataset_unit": params} if SHARDED else {})


DATASET_FILES = {
    "episodes": EPISODE_DIR,
    "frames": FRAMES,
    "joints": JOINTS,
    "audits": AUDIT,
}
DATASET_INPUTS, DATASET_PARAMS = dataset_unit(**DATASET_FILES)
DATASET_VIDEO_INPUTS, DATASET_VIDEO_PARAMS = dataset_unit(
    **DATASET_FILES, videos=COMPOSITE
)
REPORT_INPUTS, REPORT_PARAMS = dataset_unit(
    episodes=EPISODE_DIR,
    masks=MASKS,
    inpaint=INPAINT,
    videos=COMPOSITE,
    gripper=GRIPPER,
    base=BASE,
)


def episode_targets(pattern):
    """An input function: ``pattern`` for every (source, episode) of the enabled sources,
    Path B episodes included (shard mode: the markers of the jobs that write them)."""

    def targets(wildcards):
        return [t for source in SOURCES for t in _unit_targets(pattern, source)]

    return targets


def episode_morphology_targets(pattern):
    """An input function: ``pattern`` for every (source, episode, morphology)."""

    def targets(wildcards):
        return [
            t
            for m in MORPHOLOGIES
            for s in SOURCES
            for t in _unit_targets(pattern, s, m)
        ]

    return targets


_RAW_FILES = {}  # source → {episode: [dataset files]}, listed once per planning


def raw_files(wildcards):
    """The dataset files an ingest job reads (every episode of its shard): a changed raw
    file reruns exactly the episodes it feeds."""
    source = wildcards.source
    if source not in _RAW_FILES:
        _RAW_FILES[source] = e2r_sources.episode_files(source, PATH_A[source])
    files = _RAW_FILES[source]
    names = shard_members(source, wildcards.shard) if SHARDED else [wildcards.episode]
    return [_dataset_file(path) for name in names for path in files.get(name, [])]


def _dataset_file(path):
    """A raw dataset file as a job's input. Inside the working tree (a relative source path) it
    is, with a default storage provider, the object at its path under the prefix; at an
    absolute path it stays a file of the host's file system (``local()``; on Kubernetes, a
    volume mounted at that path), never an object named after it (docs/storage.md)."""
    path = str(path)
    return local(path) if os.path.isabs(path) else path


def video_input(wildcards):
    """The raw video file of a Path B job."""
    return _dataset_file(
        e2r_sources.adapter("video").video_file(
            PATH_B[wildcards.source], wildcards.video
        )
    )


def source_params(wildcards):
    """The params.yaml entry of the job's source (its params trigger reruns). With a default
    storage provider, a source inside the working tree (a relative ``path``) is read where
    Snakemake retrieved its files from the bucket (``job_path``)."""
    cfg = PARAMS["sources"][wildcards.source]
    path = cfg.get("path")
    if STORAGE_ROOT and path and not os.path.isabs(path):
        return {**cfg, "path": job_path(path)}
    return cfg


def mask_filter_params():
    """The masks section as the hands stage's mask filter runs it (a masks key it does not
    read, the temporal close, then does not rerun Path B from the hands stage on)."""
    return e2r_config.mask_filter_params(
        PARAMS["masks"], PARAMS["hands"]["mask_filter_max_side_px"]
    )


def episode_mem_mb(copies, window_frames=None, whole=0.0, base_mb=1000, extra_frames=0):
    """Memory of a job (MB) that holds ``copies`` decoded frames for each of at most
    ``window_frames`` frames (None = the whole episode, plus ``extra_frames`` read from
    beside it) plus ``whole`` of a frame for every
    frame of the episode (packed masks, stored fill pixels), from its episode.json; before
    the episode exists (dry runs, shard jobs), ``base_mb`` + 2 GB. The stages stream, so
    with a window the figure stops growing with the episode (docs/scale.md)."""

    def mem_mb(wildcards, input):
        import json
        from pathlib import Path

        meta_file = Path(input.episode) / "episode.json"
        if not meta_file.is_file():
            return base_mb + 2000
        meta = json.loads(meta_file.read_text())
        frame_mb = meta["width"] * meta["height"] * 3 / 1e6
        n = meta["num_frames"]
        held = n + extra_frames
        held = held if window_frames is None else min(held, window_frames)
        return int(base_mb + frame_mb * (copies * held + whole * n))

    return mem_mb
