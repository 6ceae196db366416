# Export (§3, App. C): one LeRobot v3.0 dataset per (source, morphology) from the curated
# frames, speed-aligned per source; then the training-mix manifests over all of them.


rule export_dataset:
    input:
        unpack(DATASET_VIDEO_INPUTS),
        code=code_files("export"),
        curated="data/curate/{source}/{morphology}/frames.parquet",
    output:
        dataset=directory("data/export/{source}/{morphology}"),
    log:
        "logs/export/{source}/{morphology}.log",
    benchmark:
        "logs/benchmarks/export/{source}/{morphology}.tsv"
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=3000,
        runtime=60,
    params:
        **DATASET_VIDEO_PARAMS,
        export=PARAMS["export"],
        source=source_params,
    script:
        "../scripts/export.py"


# A few small JSON files from the exports' metadata: on a cluster, run on the submit host.
localrules:
    manifests,


rule manifests:
    input:
        code=code_files("manifests"),
        datasets=expand(
            "data/export/{source}/{morphology}",
            source=SOURCES,
            morphology=MORPHOLOGIES,
        ),
    output:
        manifests=expand("data/manifests/{name}.json", name=MIX_NAMES),
        summaries=expand("data/manifests/{name}.md", name=MIX_NAMES),
    log:
        "logs/manifests.log",
    benchmark:
        "logs/benchmarks/manifests.tsv"
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        mix=PARAMS["mix"],
    script:
        "../scripts/manifests.py"


rule export_datasets:
    input:
        expand(
            "data/export/{source}/{morphology}",
            source=SOURCES,
            morphology=MORPHOLOGIES,
        ),


rule export:
    input:
        rules.manifests.output,
