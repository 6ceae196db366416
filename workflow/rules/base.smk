# Robot base placement (Eq. 4, Eq. 8, App. A.4): a reachability map per morphology, then
# one base search per (source, episode, morphology).


rule reach_map:
    input:
        code=code_files("reach_map"),
        robot=repo_files("robots/{morphology}.yaml"),
        mjcf=repo_files("robots/mjcf/{morphology}.xml"),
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


BASE_UNIT = JobUnit(
    "base",
    "robot",
    {
        "episode": EPISODE_DIR,
        "gripper": GRIPPER,
        "reach_map": "data/reach/{morphology}/reach_map.npz",
        "robot": repo_files("robots/{morphology}.yaml"),
    },
    {"base": BASE},
)


rule base_episode:
    input:
        **BASE_UNIT.inputs,
        code=code_files("base"),
    output:
        **BASE_UNIT.outputs,
    log:
        BASE_UNIT.path("logs/base/{source}/{episode}/{morphology}.log"),
    benchmark:
        BASE_UNIT.path("logs/benchmarks/base/{source}/{episode}/{morphology}.tsv")
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30 * EPISODES_PER_JOB,
    params:
        **BASE_UNIT.params,
        base_search=PARAMS["base_search"],
        ik=PARAMS["ik"],
    script:
        "../scripts/base.py"


rule reach:
    input:
        expand("data/reach/{morphology}/reach_map.npz", morphology=MORPHOLOGIES),


rule base:
    input:
        episode_morphology_targets(BASE),
