# Written by `make dvc-yaml` from workflow/dvc.template.yaml (edit that file): the
# package files in each stage's deps are computed from the imports of its scripts.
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
      - ego2robot/__init__.py
      - ego2robot/action/__init__.py
      - ego2robot/action/filters.py
      - ego2robot/action/gaps.py
      - ego2robot/action/retarget.py
      - ego2robot/action/trajectory.py
      - ego2robot/config.py
      - ego2robot/errors.py
      - ego2robot/geometry/__init__.py
      - ego2robot/geometry/camera.py
      - ego2robot/geometry/ego_motion.py
      - ego2robot/geometry/lens.py
      - ego2robot/geometry/plane.py
      - ego2robot/geometry/rotations.py
      - ego2robot/hands/__init__.py
      - ego2robot/hands/association.py
      - ego2robot/hands/detection.py
      - ego2robot/hands/mediapipe_estimator.py
      - ego2robot/hands/segmentation.py
      - ego2robot/hands/stage.py
      - ego2robot/hands/temporal.py
      - ego2robot/io/__init__.py
      - ego2robot/io/atomic.py
      - ego2robot/io/episode.py
      - ego2robot/io/safe_pickle.py
      - ego2robot/io/tables.py
      - ego2robot/io/video.py
      - ego2robot/io/visual.py
      - ego2robot/models/__init__.py
      - ego2robot/models/loading.py
      - ego2robot/models/sam3_video.py
      - ego2robot/models/wilor.py
      - ego2robot/plugins.py
      - ego2robot/progress.py
      - ego2robot/settings.py
      - ego2robot/sim/__init__.py
      - ego2robot/sim/human_hand.py
      - ego2robot/sim/motion.py
      - ego2robot/sim/render.py
      - ego2robot/sim/scene.py
      - ego2robot/sim/textures.py
      - ego2robot/sources/__init__.py
      - ego2robot/sources/common.py
      - ego2robot/sources/egodex.py
      - ego2robot/sources/egoverse.py
      - ego2robot/sources/folder.py
      - ego2robot/sources/synthetic.py
      - ego2robot/sources/video.py
      - ego2robot/sources/vitra.py
      - ego2robot/storage.py
      - ego2robot/visual/__init__.py
      - ego2robot/visual/depth.py
      - ego2robot/visual/homography.py
      - ego2robot/visual/masks/__init__.py
      - ego2robot/visual/masks/colour.py
      - ego2robot/visual/masks/corridors.py
      - ego2robot/visual/masks/envelope.py
      - ego2robot/visual/masks/grabcut.py
      - ego2robot/visual/masks/hand_calibration.py
      - ego2robot/visual/masks/motion.py
      - ego2robot/visual/masks/postprocess.py
      - ego2robot/visual/masks/prior.py
      - ego2robot/visual/masks/propagation.py
      - ego2robot/visual/masks/segmenter.py
      - ego2robot/visual/masks/settings.py
      - ego2robot/visual/masks/skeleton.py
      - ego2robot/visual/masks/stage.py
      - ego2robot/visual/person_prior.py
      - ego2robot/vlm/__init__.py
      - ego2robot/vlm/client.py
      - ego2robot/vlm/subtasks.py
      - ego2robot/workflow.py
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
      - ego2robot/__init__.py
      - ego2robot/action/__init__.py
      - ego2robot/action/filters.py
      - ego2robot/action/gaps.py
      - ego2robot/action/retarget.py
      - ego2robot/action/stage.py
      - ego2robot/action/trajectory.py
      - ego2robot/errors.py
      - ego2robot/geometry/__init__.py
      - ego2robot/geometry/rotations.py
      - ego2robot/io/__init__.py
      - ego2robot/io/atomic.py
      - ego2robot/io/episode.py
      - ego2robot/io/tables.py
      - ego2robot/settings.py
      - ego2robot/workflow.py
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
      - ego2robot/__init__.py
      - ego2robot/base_search/__init__.py
      - ego2robot/base_search/reach_map.py
      - ego2robot/config.py
      - ego2robot/errors.py
      - ego2robot/io/__init__.py
      - ego2robot/io/atomic.py
      - ego2robot/io/episode.py
      - ego2robot/robots/__init__.py
      - ego2robot/robots/kinematics.py
      - ego2robot/robots/menagerie.py
      - ego2robot/robots/mesh_fit.py
      - ego2robot/robots/meshes.py
      - ego2robot/robots/mjcf.py
      - ego2robot/robots/registry.py
      - ego2robot/robots/robot.py
      - ego2robot/workflow.py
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
      - ego2robot/__init__.py
      - ego2robot/config.py
      - ego2robot/errors.py
      - ego2robot/geometry/__init__.py
      - ego2robot/geometry/camera.py
      - ego2robot/geometry/plane.py
      - ego2robot/hands/__init__.py
      - ego2robot/hands/detection.py
      - ego2robot/hands/mediapipe_estimator.py
      - ego2robot/io/__init__.py
      - ego2robot/io/atomic.py
      - ego2robot/io/episode.py
      - ego2robot/io/tables.py
      - ego2robot/io/video.py
      - ego2robot/io/visual.py
      - ego2robot/models/__init__.py
      - ego2robot/models/depth_anything.py
      - ego2robot/models/loading.py
      - ego2robot/models/propainter.py
      - ego2robot/models/sam3_video.py
      - ego2robot/models/wilor.py
      - ego2robot/plugins.py
      - ego2robot/progress.py
      - ego2robot/settings.py
      - ego2robot/visual/__init__.py
      - ego2robot/visual/depth.py
      - ego2robot/visual/depth_stage.py
      - ego2robot/visual/homography.py
      - ego2robot/visual/masks/__init__.py
      - ego2robot/visual/masks/colour.py
      - ego2robot/visual/masks/corridors.py
      - ego2robot/visual/masks/envelope.py
      - ego2robot/visual/masks/grabcut.py
      - ego2robot/visual/masks/hand_calibration.py
      - ego2robot/visual/masks/motion.py
      - ego2robot/visual/masks/postprocess.py
      - ego2robot/visual/masks/prior.py
      - ego2robot/visual/masks/propagation.py
      - ego2robot/visual/masks/segmenter.py
      - ego2robot/visual/masks/settings.py
      - ego2robot/visual/masks/skeleton.py
      - ego2robot/visual/masks/stage.py
      - ego2robot/visual/person_prior.py
      - ego2robot/visual/removal/__init__.py
      - ego2robot/visual/removal/fill.py
      - ego2robot/visual/removal/regions.py
      - ego2robot/visual/removal/registration.py
      - ego2robot/visual/removal/settings.py
      - ego2robot/visual/removal/spatial.py
      - ego2robot/visual/removal/stage.py
      - ego2robot/workflow.py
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
      - ego2robot/__init__.py
      - ego2robot/action/__init__.py
      - ego2robot/action/filters.py
      - ego2robot/action/gaps.py
      - ego2robot/base_search/__init__.py
      - ego2robot/base_search/grid.py
      - ego2robot/base_search/keyframes.py
      - ego2robot/base_search/reach_map.py
      - ego2robot/base_search/search.py
      - ego2robot/base_search/stage.py
      - ego2robot/config.py
      - ego2robot/curation/__init__.py
      - ego2robot/curation/person_check.py
      - ego2robot/errors.py
      - ego2robot/geometry/__init__.py
      - ego2robot/geometry/camera.py
      - ego2robot/geometry/plane.py
      - ego2robot/geometry/rotations.py
      - ego2robot/io/__init__.py
      - ego2robot/io/atomic.py
      - ego2robot/io/episode.py
      - ego2robot/io/tables.py
      - ego2robot/io/video.py
      - ego2robot/io/visual.py
      - ego2robot/progress.py
      - ego2robot/render/__init__.py
      - ego2robot/render/camera.py
      - ego2robot/render/robot_render.py
      - ego2robot/render/stage.py
      - ego2robot/robots/__init__.py
      - ego2robot/robots/ik.py
      - ego2robot/robots/kinematics.py
      - ego2robot/robots/menagerie.py
      - ego2robot/robots/mesh_fit.py
      - ego2robot/robots/meshes.py
      - ego2robot/robots/mjcf.py
      - ego2robot/robots/registry.py
      - ego2robot/robots/robot.py
      - ego2robot/settings.py
      - ego2robot/visual/__init__.py
      - ego2robot/visual/composite.py
      - ego2robot/visual/person_prior.py
      - ego2robot/workflow.py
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
      - ego2robot/__init__.py
      - ego2robot/action/__init__.py
      - ego2robot/action/camera_actions.py
      - ego2robot/action/filters.py
      - ego2robot/action/gaps.py
      - ego2robot/action/state_action.py
      - ego2robot/curation/__init__.py
      - ego2robot/curation/l1.py
      - ego2robot/curation/l2.py
      - ego2robot/curation/l3.py
      - ego2robot/curation/person_check.py
      - ego2robot/curation/stage.py
      - ego2robot/errors.py
      - ego2robot/geometry/__init__.py
      - ego2robot/geometry/camera.py
      - ego2robot/io/__init__.py
      - ego2robot/io/atomic.py
      - ego2robot/io/curated.py
      - ego2robot/io/episode.py
      - ego2robot/io/rendered.py
      - ego2robot/io/tables.py
      - ego2robot/io/video.py
      - ego2robot/settings.py
      - ego2robot/visual/__init__.py
      - ego2robot/visual/person_prior.py
      - ego2robot/vlm/__init__.py
      - ego2robot/vlm/client.py
      - ego2robot/workflow.py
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
      - ego2robot/__init__.py
      - ego2robot/action/__init__.py
      - ego2robot/action/camera_actions.py
      - ego2robot/action/filters.py
      - ego2robot/action/gaps.py
      - ego2robot/action/state_action.py
      - ego2robot/errors.py
      - ego2robot/export/__init__.py
      - ego2robot/export/lerobot/__init__.py
      - ego2robot/export/lerobot/layout.py
      - ego2robot/export/lerobot/stats.py
      - ego2robot/export/lerobot/tables.py
      - ego2robot/export/lerobot/video.py
      - ego2robot/export/lerobot/writer.py
      - ego2robot/export/manifests.py
      - ego2robot/export/speed.py
      - ego2robot/export/stage.py
      - ego2robot/geometry/__init__.py
      - ego2robot/geometry/camera.py
      - ego2robot/io/__init__.py
      - ego2robot/io/atomic.py
      - ego2robot/io/curated.py
      - ego2robot/io/episode.py
      - ego2robot/io/rendered.py
      - ego2robot/io/tables.py
      - ego2robot/io/video.py
      - ego2robot/progress.py
      - ego2robot/settings.py
      - ego2robot/storage.py
      - ego2robot/workflow.py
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
      - ego2robot/__init__.py
      - ego2robot/action/__init__.py
      - ego2robot/action/camera_actions.py
      - ego2robot/action/filters.py
      - ego2robot/action/gaps.py
      - ego2robot/action/state_action.py
      - ego2robot/errors.py
      - ego2robot/export/__init__.py
      - ego2robot/export/lerobot/__init__.py
      - ego2robot/export/lerobot/layout.py
      - ego2robot/export/lerobot/stats.py
      - ego2robot/export/lerobot/tables.py
      - ego2robot/export/lerobot/video.py
      - ego2robot/export/lerobot/writer.py
      - ego2robot/export/manifests.py
      - ego2robot/export/speed.py
      - ego2robot/export/stage.py
      - ego2robot/geometry/__init__.py
      - ego2robot/geometry/camera.py
      - ego2robot/io/__init__.py
      - ego2robot/io/atomic.py
      - ego2robot/io/curated.py
      - ego2robot/io/episode.py
      - ego2robot/io/rendered.py
      - ego2robot/io/tables.py
      - ego2robot/io/video.py
      - ego2robot/progress.py
      - ego2robot/settings.py
      - ego2robot/storage.py
      - ego2robot/workflow.py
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
      - ego2robot/__init__.py
      - ego2robot/errors.py
      - ego2robot/geometry/__init__.py
      - ego2robot/geometry/plane.py
      - ego2robot/io/__init__.py
      - ego2robot/io/atomic.py
      - ego2robot/io/episode.py
      - ego2robot/io/tables.py
      - ego2robot/io/video.py
      - ego2robot/io/visual.py
      - ego2robot/report/__init__.py
      - ego2robot/report/figures.py
      - ego2robot/report/stage.py
      - ego2robot/workflow.py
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
