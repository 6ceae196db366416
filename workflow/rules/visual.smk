# Visual alignment of one episode (§3.2, App. A.4): person masks, hand removal and scene
# depth, each one job per (source, episode).


rule masks_episode:
    input:
        code=code_files("visual", "io", "plugins.py"),
        episode="data/episodes/{source}/{episode}",
    output:
        masks="data/visual/{source}/{episode}/masks.npz",
    log:
        "logs/masks/{source}/{episode}.log",
    benchmark:
        "logs/benchmarks/masks/{source}/{episode}.tsv"
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=episode_mem_mb(copies=2),
        runtime=30,
    params:
        masks=PARAMS["masks"],
    script:
        "../scripts/masks.py"


rule inpaint_episode:
    input:
        code=code_files("visual", "io", "plugins.py"),
        episode="data/episodes/{source}/{episode}",
        masks="data/visual/{source}/{episode}/masks.npz",
    output:
        inpaint="data/visual/{source}/{episode}/inpaint.npz",
    log:
        "logs/inpaint/{source}/{episode}.log",
    benchmark:
        "logs/benchmarks/inpaint/{source}/{episode}.tsv"
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=episode_mem_mb(copies=3),
        runtime=30,
    params:
        inpaint=PARAMS["inpaint"],
    script:
        "../scripts/inpaint.py"


rule depth_episode:
    input:
        code=code_files("visual", "io", "plugins.py"),
        episode="data/episodes/{source}/{episode}",
        gripper="data/action/{source}/{episode}/gripper.parquet",
        masks="data/visual/{source}/{episode}/masks.npz",
    output:
        depth="data/visual/{source}/{episode}/depth.npz",
    log:
        "logs/depth/{source}/{episode}.log",
    benchmark:
        "logs/benchmarks/depth/{source}/{episode}.tsv"
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=episode_mem_mb(copies=1),
        runtime=30,
    params:
        depth=PARAMS["depth"],
    script:
        "../scripts/depth.py"


rule visual:
    input:
        episode_targets("data/visual/{source}/{episode}/masks.npz"),
        episode_targets("data/visual/{source}/{episode}/inpaint.npz"),
        episode_targets("data/visual/{source}/{episode}/depth.npz"),
