# Robot base placement (Eq. 4, Eq. 8, App. A.4): a reachability map per morphology, then
# one base search per (source, episode, morphology).


rule reach_map:
    input:
        code=code_files("base_search/reach_map.py", "robots"),
        robot="robots/{morphology}.yaml",
        mjcf="robots/mjcf/{morphology}.xml",
    output:
        reach_map="data/reach/{morphology}/reach_map.npz",
    log:
        "logs/reach/{morphology}.log",
    benchmark:
        "logs/benchmarks/reach/{morphology}.tsv"
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=15,
    params:
        reach_map=PARAMS["base_search"]["reach_map"],
    script:
        "../scripts/reach_map.py"


rule base_episode:
    input:
        code=code_files("base_search", "robots", "action", "io"),
        episode="data/episodes/{source}/{episode}",
        gripper="data/action/{source}/{episode}/gripper.parquet",
        reach_map="data/reach/{morphology}/reach_map.npz",
        robot="robots/{morphology}.yaml",
    output:
        base="data/robot/{source}/{episode}/{morphology}/base.json",
    log:
        "logs/base/{source}/{episode}/{morphology}.log",
    benchmark:
        "logs/benchmarks/base/{source}/{episode}/{morphology}.tsv"
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    params:
        base_search=PARAMS["base_search"],
        ik=PARAMS["ik"],
    script:
        "../scripts/base.py"


rule reach:
    input:
        expand("data/reach/{morphology}/reach_map.npz", morphology=MORPHOLOGIES),


rule base:
    input:
        episode_morphology_targets(
            "data/robot/{source}/{episode}/{morphology}/base.json"
        ),
