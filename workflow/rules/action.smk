# Action alignment (§3.1, App. A.3): one job per (source, episode) turns the hand keypoints
# into smooth world-frame gripper trajectories (with camera-frame copies).

ACTION = JobUnit("action", "action", {"episode": EPISODE_DIR}, {"gripper": GRIPPER})


rule action_episode:
    input:
        **ACTION.inputs,
        code=code_files("action"),
    output:
        **ACTION.outputs,
    log:
        ACTION.path("logs/action/{source}/{episode}.log"),
    benchmark:
        ACTION.path("logs/benchmarks/action/{source}/{episode}.tsv")
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10 * EPISODES_PER_JOB,
    params:
        **ACTION.params,
        action=PARAMS["action"],
    script:
        "../scripts/action.py"


rule action:
    input:
        episode_targets(GRIPPER),
