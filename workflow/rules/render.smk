# Robot rendering (§3.2, App. A.4/A.6): per (source, episode, morphology), IK tracking of the
# gripper trajectory from the searched base, the robot rendered from the episode's camera
# and composited (Eq. 9) into the inpainted video, with the per-frame facts L1 needs.


rule render_episode:
    input:
        code=code_files("render", "robots", "visual/composite.py", "io"),
        episode="data/episodes/{source}/{episode}",
        gripper="data/action/{source}/{episode}/gripper.parquet",
        base="data/robot/{source}/{episode}/{morphology}/base.json",
        masks="data/visual/{source}/{episode}/masks.npz",
        inpaint="data/visual/{source}/{episode}/inpaint.npz",
        depth="data/visual/{source}/{episode}/depth.npz",
        robot="robots/{morphology}.yaml",
    output:
        video="data/robot/{source}/{episode}/{morphology}/composite.mp4",
        joints="data/robot/{source}/{episode}/{morphology}/joints.npz",
        frames="data/robot/{source}/{episode}/{morphology}/frames.parquet",
    log:
        "logs/render/{source}/{episode}/{morphology}.log",
    benchmark:
        "logs/benchmarks/render/{source}/{episode}/{morphology}.tsv"
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=episode_mem_mb(copies=1),
        runtime=30,
    params:
        ik=PARAMS["ik"],
        render=PARAMS["render"],
        composite=PARAMS["composite"],
    script:
        "../scripts/render.py"


rule render:
    input:
        episode_morphology_targets(
            "data/robot/{source}/{episode}/{morphology}/composite.mp4"
        ),
