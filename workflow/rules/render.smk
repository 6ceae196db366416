# Robot rendering (§3.2, App. A.4/A.6): per (source, episode, morphology), IK tracking of the
# gripper trajectory from the searched base, the robot rendered from the episode's camera
# and composited (Eq. 9) into the inpainted video, with the per-frame facts L1 needs.

RENDER_UNIT = JobUnit(
    "render",
    "robot",
    {
        "episode": EPISODE_DIR,
        "gripper": GRIPPER,
        "base": BASE,
        "masks": MASKS,
        "inpaint": INPAINT,
        "depth": DEPTH,
        "robot": repo_files("robots/{morphology}.yaml"),
    },
    {"video": COMPOSITE, "joints": JOINTS, "frames": FRAMES},
)


rule render_episode:
    input:
        **RENDER_UNIT.inputs,
        code=code_files("render"),
    output:
        **RENDER_UNIT.outputs,
    log:
        RENDER_UNIT.path("logs/render/{source}/{episode}/{morphology}.log"),
    benchmark:
        RENDER_UNIT.path("logs/benchmarks/render/{source}/{episode}/{morphology}.tsv")
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=episode_mem_mb(copies=1, window_frames=2, whole=0.4),
        runtime=30 * EPISODES_PER_JOB,
    params:
        **RENDER_UNIT.params,
        ik=PARAMS["ik"],
        render=PARAMS["render"],
        composite=PARAMS["composite"],
        person_visible=PARAMS["curation"]["person_visible"],
    script:
        "../scripts/render.py"


rule render:
    input:
        episode_morphology_targets(COMPOSITE),
