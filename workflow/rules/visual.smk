# Visual alignment of one episode (§3.2, App. A.4): person masks, hand removal and scene
# depth, each one job per (source, episode).

from ego2robot.visual.removal.settings import inpaint_context_frames

# Frames either side of an inpaint block that the inpainter reads (its memory window).
INPAINT_CONTEXT = inpaint_context_frames(PARAMS["inpaint"])
MASKS_UNIT = JobUnit("masks", "visual", {"episode": EPISODE_DIR}, {"masks": MASKS})
INPAINT_UNIT = JobUnit(
    "inpaint", "visual", {"episode": EPISODE_DIR, "masks": MASKS}, {"inpaint": INPAINT}
)
DEPTH_UNIT = JobUnit(
    "depth",
    "visual",
    {"episode": EPISODE_DIR, "gripper": GRIPPER, "masks": MASKS},
    {"depth": DEPTH},
)


rule masks_episode:
    input:
        **MASKS_UNIT.inputs,
        code=code_files("masks"),
    output:
        **MASKS_UNIT.outputs,
    log:
        MASKS_UNIT.path("logs/masks/{source}/{episode}.log"),
    benchmark:
        MASKS_UNIT.path("logs/benchmarks/masks/{source}/{episode}.tsv")
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        # measured: ~5 frame copies per frame of a chunk (benchmarks/throughput.py)
        mem_mb=episode_mem_mb(
            copies=5, window_frames=PARAMS["masks"]["chunk_frames"], whole=0.1
        ),
        runtime=30 * EPISODES_PER_JOB,
    params:
        **MASKS_UNIT.params,
        masks=PARAMS["masks"],
        landmarker=PARAMS["hands"]["settings"]["builtin"],
    script:
        "../scripts/masks.py"


rule inpaint_episode:
    input:
        unpack(adjacent_inputs),
        **INPAINT_UNIT.inputs,
        code=code_files("inpaint"),
    output:
        **INPAINT_UNIT.outputs,
    log:
        INPAINT_UNIT.path("logs/inpaint/{source}/{episode}.log"),
    benchmark:
        INPAINT_UNIT.path("logs/benchmarks/inpaint/{source}/{episode}.tsv")
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=episode_mem_mb(
            copies=5,
            window_frames=PARAMS["inpaint"]["block_frames"] + 2 * INPAINT_CONTEXT,
            whole=0.4,
            # Path B: the adjacent episodes' frames the fill also reads
            extra_frames=2 * INPAINT_CONTEXT * PARAMS["inpaint"]["adjacent_episodes"],
        ),
        runtime=30 * EPISODES_PER_JOB,
    params:
        **INPAINT_UNIT.params,
        # adjacent_episodes None: it acts through `adjacent`, so turning it on or off reruns
        # only the Path B fills whose lists change
        inpaint={**PARAMS["inpaint"], "adjacent_episodes": None},
        adjacent=adjacent_params,
    script:
        "../scripts/inpaint.py"


rule depth_episode:
    input:
        **DEPTH_UNIT.inputs,
        code=code_files("depth"),
    output:
        **DEPTH_UNIT.outputs,
    log:
        DEPTH_UNIT.path("logs/depth/{source}/{episode}.log"),
    benchmark:
        DEPTH_UNIT.path("logs/benchmarks/depth/{source}/{episode}.tsv")
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=episode_mem_mb(copies=1),
        runtime=30 * EPISODES_PER_JOB,
    params:
        **DEPTH_UNIT.params,
        depth=PARAMS["depth"],
    script:
        "../scripts/depth.py"


rule visual:
    input:
        episode_targets(MASKS),
        episode_targets(INPAINT),
        episode_targets(DEPTH),
