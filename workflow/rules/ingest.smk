# Path A ingest: one job per (source, episode) turns a dataset's files into the standard
# episode folder (episode.json, rgb.mp4, camera.parquet, hands.parquet[, gt/]).

INGEST = JobUnit(
    "ingest", "episodes", {}, {"episode": directory(EPISODE_DIR)}, sources=PATH_A
)


rule ingest_episode:
    input:
        code=code_files("ingest"),
        raw=raw_files,
    output:
        **INGEST.outputs,
    log:
        INGEST.path("logs/ingest/{source}/{episode}.log"),
    benchmark:
        INGEST.path("logs/benchmarks/ingest/{source}/{episode}.tsv")
    wildcard_constraints:
        source=_names(PATH_A),
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=3000,
        runtime=30 * EPISODES_PER_JOB,
    params:
        **INGEST.params,
        source=source_params,
    script:
        "../scripts/ingest.py"


rule ingest:
    input:
        episode_targets(EPISODE_DIR),
