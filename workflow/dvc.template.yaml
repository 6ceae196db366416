## The template of dvc.yaml: `make dvc-yaml` writes dvc.yaml from it, replacing each
## `- code: [script, ...]` dep with the package files those workflow/scripts run, computed
## from their imports (ego2robot/versioning/code_inputs.py) as the Snakefile rules do, and
## dropping these `##` lines. tests/test_code_inputs.py fails when the committed dvc.yaml
## differs from what it writes.
# One DVC stage per pipeline stage. Each `cmd` runs Snakemake for that stage's aggregate
# target, so parallelism lives inside Snakemake; `params:` are the params.yaml sections the
# stage reads; `deps:` its code and upstream outputs; `outs:` its data/ folder with
# `persist: true` (otherwise DVC deletes the folder first and every job reruns). After the
# Snakemake run, `ego2robot finish-stage` exports the stage's Snakemake records into its
# folder (restored outputs stay up to date after `dvc pull`) and writes its `metrics:` /
# `plots:` files under metrics/ (git-tracked, `cache: false`; docs/versioning.md).
stages:
  # Path A ingest and Path B (hands → segment checkpoint → episodes) both end in
  # data/episodes, so they are one DVC stage; Path B's intermediates (data/hands,
  # data/segments) exist only with a video source and are not DVC outputs.
  ingest:
    cmd: snakemake --cores all --workflow-profile workflow/profiles/default ingest && ego2robot finish-stage ingest
    params:
      - workflow
      - sources
      - hands
      - segment
      - vlm
      # The gripper width that the built-in segmentation cuts at (config.grasp_params).
      - action.virtual_fingertip
      - action.min_width_m
      - action.min_cross_norm_m
      # A.1's mask filter runs the masks stage's segmenter: every masks key it reads (not
      # postprocess.temporal_close_frames, which it turns off; config.mask_filter_params).
      - masks.segmenter
      - masks.settings
      - masks.text_prompt
      - masks.anchor
      - masks.chunk_frames
      - masks.chunk_overlap_frames
      - masks.postprocess.max_gap_fill_frames
      - masks.postprocess.min_area_ratio
      - masks.postprocess.median_window_frames
      - masks.postprocess.keep_own_pixels
      - masks.postprocess.close_kernel_px
      - masks.postprocess.close_kernel_shape
    deps:
      # The package files its rules' scripts run (ego2robot.versioning.code_inputs).
      - code: [ingest, hands, segment, episode_from_segment]
      - workflow/rules/ingest.smk
      - workflow/rules/hands.smk
      - workflow/rules/common.smk
      - workflow/scripts/ingest.py
      - workflow/scripts/hands.py
      - workflow/scripts/segment.py
      - workflow/scripts/episode_from_segment.py
      # Raw datasets tracked with `dvc add data/raw/<name>` (data/raw/README.md).
      - data/raw
    outs:
      - data/episodes:
          persist: true
    metrics:
      - metrics/ingest.json:
          cache: false
  action:
    cmd: snakemake --cores all --workflow-profile workflow/profiles/default action && ego2robot finish-stage action
    params:
      - workflow
      - action
    deps:
      # The package files its rules' scripts run (ego2robot.versioning.code_inputs).
      - code: [action]
      - workflow/rules/action.smk
      - workflow/scripts/action.py
      - data/episodes
    outs:
      - data/action:
          persist: true
  reach:
    cmd: snakemake --cores all --workflow-profile workflow/profiles/default reach && ego2robot finish-stage reach
    params:
      - base_search.reach_map
    deps:
      # The package files its rules' scripts run (ego2robot.versioning.code_inputs).
      - code: [reach_map]
      - robots
      - workflow/rules/base.smk
      - workflow/scripts/reach_map.py
    outs:
      - data/reach:
          persist: true
  visual:
    cmd: snakemake --cores all --workflow-profile workflow/profiles/default visual && ego2robot finish-stage visual
    params:
      - workflow
      - masks
      - hands.settings.builtin
      - inpaint
      - depth
    deps:
      # The package files its rules' scripts run (ego2robot.versioning.code_inputs).
      - code: [masks, inpaint, depth]
      - workflow/rules/visual.smk
      - workflow/scripts/masks.py
      - workflow/scripts/inpaint.py
      - workflow/scripts/depth.py
      - data/episodes
      - data/action
    outs:
      - data/visual:
          persist: true
    metrics:
      - metrics/visual.json:
          cache: false
  # Base search and rendering share data/robot/{source}/{episode}/{morphology}/ (DVC
  # outputs cannot nest), so they are one DVC stage; Snakemake inside reruns only the
  # rules whose params or inputs changed (a render knob does not redo the base search).
  robot:
    cmd: snakemake --cores all --workflow-profile workflow/profiles/default render && ego2robot finish-stage robot
    params:
      - workflow
      - base_search
      - ik
      - render
      - composite
      - curation.person_visible
    deps:
      # The package files its rules' scripts run (ego2robot.versioning.code_inputs).
      - code: [base, render]
      - robots
      - workflow/rules/base.smk
      - workflow/rules/render.smk
      - workflow/scripts/base.py
      - workflow/scripts/render.py
      - data/action
      - data/reach
      - data/visual
    outs:
      - data/robot:
          persist: true
    metrics:
      - metrics/robot.json:
          cache: false
  # L3 audits, L1 + L2 per dataset, and the reports (data/curate).
  curate:
    cmd: snakemake --cores all --workflow-profile workflow/profiles/default curate && ego2robot finish-stage curate
    params:
      - workflow
      - curation
      - vlm
    deps:
      # The package files its rules' scripts run (ego2robot.versioning.code_inputs).
      - code: [audit, curate]
      - workflow/rules/curate.smk
      - workflow/scripts/audit.py
      - workflow/scripts/curate.py
      - data/episodes
      - data/robot
    outs:
      - data/curate:
          persist: true
    metrics:
      - metrics/curate.json:
          cache: false
    plots:
      - metrics/plots/curate_kept_vs_max_invalid_ratio.csv:
          cache: false
          x: max_invalid_ratio
          y: kept_episodes
          title: Episodes kept vs curation.l2.max_invalid_ratio
  export:
    cmd: snakemake --cores all --workflow-profile workflow/profiles/default export_datasets && ego2robot finish-stage export
    params:
      - workflow
      - export
      - sources
    deps:
      # The package files its rules' scripts run (ego2robot.versioning.code_inputs).
      - code: [export]
      - workflow/rules/export.smk
      - workflow/scripts/export.py
      - data/episodes
      - data/robot
      - data/curate
    outs:
      - data/export:
          persist: true
    metrics:
      - metrics/export.json:
          cache: false
  manifests:
    cmd: snakemake --cores all --workflow-profile workflow/profiles/default manifests && ego2robot finish-stage manifests
    params:
      - mix
    deps:
      # The package files its rules' scripts run (ego2robot.versioning.code_inputs).
      - code: [manifests]
      - workflow/rules/export.smk
      - workflow/scripts/manifests.py
      - data/export
    outs:
      - data/manifests:
          persist: true
  # The figures of Snakemake's report (`snakemake --report report.html` embeds them).
  report:
    cmd: snakemake --cores all --workflow-profile workflow/profiles/default report_figures && ego2robot finish-stage report
    params:
      - workflow
    deps:
      # The package files its rules' scripts run (ego2robot.versioning.code_inputs).
      - code: [report]
      - workflow/rules/report.smk
      - workflow/scripts/report.py
      - docs/robots.png
      - data/episodes
      - data/action
      - data/visual
      - data/robot
      - data/curate
    outs:
      - data/report:
          persist: true
