# Path B (App. A.1–A.2): raw videos → tracked hands → subtask episodes. The segment
# checkpoint decides how many episodes a video yields; the aggregate targets read it.


rule hands_video:
    input:
        code=code_files("hands"),
        video=video_input,
    output:
        hands=directory("data/hands/{source}/{video}"),
    log:
        "logs/hands/{source}/{video}.log",
    benchmark:
        "logs/benchmarks/hands/{source}/{video}.tsv"
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=6000,
        runtime=60,
    params:
        source=source_params,
        hands=PARAMS["hands"],
        masks=mask_filter_params(),
    script:
        "../scripts/hands.py"


checkpoint segment_video:
    input:
        code=code_files("segment"),
        hands="data/hands/{source}/{video}",
    output:
        segments="data/segments/{source}/{video}.json",
    log:
        "logs/segment/{source}/{video}.log",
    benchmark:
        "logs/benchmarks/segment/{source}/{video}.tsv"
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        segment=PARAMS["segment"],
        vlm=PARAMS["vlm"],
        grasp=e2r_config.grasp_params(PARAMS),
    script:
        "../scripts/segment.py"


rule episode_from_segment:
    input:
        code=code_files("episode_from_segment"),
        hands="data/hands/{source}/{video}",
        segments="data/segments/{source}/{video}.json",
    output:
        episode=directory("data/episodes/{source}/{video}-{k}"),
    log:
        "logs/segment/{source}/{video}-{k}.log",
    benchmark:
        "logs/benchmarks/segment/{source}/{video}-{k}.tsv"
    wildcard_constraints:
        source=_names(PATH_B),
        k=r"\d{3}",
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/episode_from_segment.py"
