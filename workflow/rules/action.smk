# Action alignment (§3.1, App. A.3): one job per (source, episode) turns the hand keypoints
# into smooth world-frame gripper trajectories (with camera-frame copies).


rule action_episode:
    input:
        code=code_files("action", "io", "geometry"),
        episode="data/episodes/{source}/{episode}",
    output:
        gripper="data/action/{source}/{episode}/gripper.parquet",
    log:
        "logs/action/{source}/{episode}.log",
    benchmark:
        "logs/benchmarks/action/{source}/{episode}.tsv"
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        action=PARAMS["action"],
    script:
        "../scripts/action.py"


rule action:
    input:
        episode_targets("data/action/{source}/{episode}/gripper.parquet"),
