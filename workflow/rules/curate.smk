# Quality curation (§3.3, App. A.5): the L3 VLM audit per (source, episode, morphology), then
# L1 + L2 + the L3 decisions per dataset (source × morphology), with its report.

AUDIT_UNIT = JobUnit(
    "audit", "curate", {"episode": EPISODE_DIR, "video": COMPOSITE}, {"audit": AUDIT}
)


rule audit_episode:
    input:
        **AUDIT_UNIT.inputs,
        code=code_files("audit"),
    output:
        **AUDIT_UNIT.outputs,
    log:
        AUDIT_UNIT.path("logs/audit/{source}/{morphology}/{episode}.log"),
    benchmark:
        AUDIT_UNIT.path("logs/benchmarks/audit/{source}/{morphology}/{episode}.tsv")
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=30 * EPISODES_PER_JOB,
    params:
        **AUDIT_UNIT.params,
        l3=PARAMS["curation"]["l3"],
        vlm=VLM_AUDIT_PARAMS,
    script:
        "../scripts/audit.py"


rule curate_dataset:
    input:
        unpack(DATASET_INPUTS),
        code=code_files("curate"),
    output:
        frames="data/curate/{source}/{morphology}/frames.parquet",
        report="data/curate/{source}/{morphology}/report.json",
        summary="data/curate/{source}/{morphology}/report.md",
    log:
        "logs/curate/{source}/{morphology}.log",
    benchmark:
        "logs/benchmarks/curate/{source}/{morphology}.tsv"
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    params:
        **DATASET_PARAMS,
        curation=PARAMS["curation"],
    script:
        "../scripts/curate.py"


rule curate:
    input:
        expand(
            "data/curate/{source}/{morphology}/report.json",
            source=SOURCES,
            morphology=MORPHOLOGIES,
        ),
