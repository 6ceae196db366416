$schema: "https://json-schema.org/draft/2020-12/schema"
# JSON Schema for params.yaml, used at start-up by snakemake.utils.validate(config, ...).
# Every object is closed (additionalProperties: false) so a misspelt key fails, and lists
# its keys as required. Written to validate identically under draft-07 and 2020-12
# (Snakemake 9 validates with the 2020-12 validator): no tuple-form `items`, and no boolean
# subschemas (Snakemake's default-filling validator cannot descend into them).
# Free-form objects exist in one place only: a plug-in's settings (plug-in-defined keys,
# checked by the plug-in when it loads); the built-in segmenter's and inpainter's settings
# and ProPainter's are spelt out below.
description: Ego2Robot workflow parameters (params.yaml)
type: object
additionalProperties: false
required: [workflow, sources, robots, hands, segment, vlm, action, masks, inpaint, depth, base_search,
           ik, render, composite, curation, export, mix]

definitions:
  fraction:
    type: number
    minimum: 0
    maximum: 1
  positive_number:
    type: number
    exclusiveMinimum: 0
  nonnegative_number:
    type: number
    minimum: 0
  count:
    type: integer
    minimum: 1
  nonnegative_int:
    type: integer
    minimum: 0
  seed:
    type: integer
    minimum: 0
  nonempty_string:
    type: string
    minLength: 1
  prompt:
    type: string
    minLength: 1
  plugin_name:
    description: a plug-in registered under the step's entry-point group; builtin = the CPU implementation
    type: string
    pattern: "^[A-Za-z_][A-Za-z0-9_.-]*$"
  model_device: {enum: [auto, cpu, cuda]}
  model_dtype: {enum: [auto, float32, float16, bfloat16]}
  plugin_settings:
    description: settings per plug-in name; the entry for the plug-in named by the step is passed to it
    type: object
    propertyNames:
      $ref: "#/definitions/plugin_name"
    additionalProperties:
      type: object
  unit_interval_range:
    description: "[low, high] with 0 <= low <= high <= 1"
    type: array
    minItems: 2
    maxItems: 2
    items:
      $ref: "#/definitions/fraction"
  morphology:
    type: string
    enum: [panda, kinova_gen3, iiwa, sawyer, fr3, xarm7, ur5e, ur10e, jaco, viperx, widowx,
           arx_l5, piper, yam, aloha_agilex]
  morphology_list:
    type: array
    minItems: 1
    uniqueItems: true
    items:
      $ref: "#/definitions/morphology"
  angle_list_deg:
    type: array
    minItems: 1
    items:
      type: number
      minimum: -180
      maximum: 180
  reach_fraction_list:
    type: array
    minItems: 1
    items:
      type: number
      minimum: -2
      maximum: 2

  source:
    type: object
    additionalProperties: false
    required: [adapter, path, enabled, speed_factor]
    properties:
      adapter:
        type: string
        enum: [synthetic, folder, egodex, vitra, egoverse, video]
      path:
        type: [string, "null"]
      enabled:
        type: boolean
      allow_empty:
        description: an empty source is allowed (default false = an empty listing fails the run in one line)
        type: boolean
      speed_factor:
        description: export frame-rate factor (§3.1 / A.3 speed alignment)
        type: number
        exclusiveMinimum: 0
        maximum: 1
      # synthetic only
      seed:
        $ref: "#/definitions/seed"
      episodes:
        type: object
        additionalProperties: false
        required: [right, left, bimanual]
        properties:
          right: {$ref: "#/definitions/nonnegative_int"}
          left: {$ref: "#/definitions/nonnegative_int"}
          bimanual: {$ref: "#/definitions/nonnegative_int"}
      width:
        type: integer
        minimum: 16
        maximum: 4096
      height:
        type: integer
        minimum: 16
        maximum: 4096
      fps:
        type: number
        exclusiveMinimum: 0
        maximum: 240
      fovy_deg:
        type: number
        minimum: 10
        maximum: 150
      duration_s:
        type: number
        exclusiveMinimum: 0
        maximum: 600
      # egoverse only
      keypoints_frame:
        description: frame of the EgoVerse keypoint arrays (world = same frame as obs_head_pose)
        enum: [world, camera]
      keypoint_order:
        description: point order of the EgoVerse keypoint arrays (auto = from the embodiment and schema_version; docs/sources.md)
        enum: [auto, mano, aria, mediapipe]
      annotation_end:
        description: how EgoVerse annotations' end_idx is read (exclusive = the spec, inclusive = older reader code)
        enum: [exclusive, inclusive]
      # vitra only
      videos:
        description: >-
          VITRA-1M video folder per dataset kind (epic, ssv2, or another file-name prefix in
          lower case), relative to path; default Video/Epic-Kitchen_root, Video/Somethingsomething-v2_root,
          Video/<Prefix>_root. Ego4D / EgoExo4D are set in undistorted_videos only.
        type: object
        propertyNames:
          not: {enum: [ego4d, egoexo4d]}
        additionalProperties: {$ref: "#/definitions/nonempty_string"}
      undistorted_videos:
        description: >-
          folders of the Ego4D / EgoExo4D videos undistorted with VITRA's data/preprocessing
          scripts (their annotations assume undistorted frames), relative to path; null = those
          episodes fail in one line
        type: object
        additionalProperties: false
        properties:
          ego4d: {type: ["null", string]}
          egoexo4d: {type: ["null", string]}
      # video only
      task:
        type: [string, "null"]
      camera_motion:
        description: estimate the head camera's motion from the background, or take it as fixed
        enum: [estimate, static]
      # every adapter that writes a video (video, egodex, vitra, egoverse)
      max_side_px:
        description: downscale videos whose long side is larger (null = keep the size)
        type: ["null", integer]
        minimum: 64
      max_duration_s:
        description: use only the first seconds of each video (null = all of it)
        type: ["null", number]
        exclusiveMinimum: 0
      intrinsics:
        description: null, or pinhole intrinsics in pixels
        type: ["null", object]
        additionalProperties: false
        required: [fx, fy, cx, cy]
        properties:
          fx: {$ref: "#/definitions/positive_number"}
          fy: {$ref: "#/definitions/positive_number"}
          cx: {type: number}
          cy: {type: number}
      distortion:
        description: >-
          null (frames taken as pinhole), or the lens the video was recorded through: its
          frames are undistorted at the source (ego2robot.geometry.lens, docs/sources.md)
        type: ["null", object]
        additionalProperties: false
        required: [model]
        properties:
          model:
            description: radtan (OpenCV k1 k2 p1 p2 [k3 [k4 k5 k6]]) | fisheye (Kannala-Brandt k1..k4)
            enum: [radtan, fisheye]
          coeffs:
            description: the model's coefficients (null = all zero, the ideal lens of that model)
            type: ["null", array]
            items: {type: number}
          balance:
            description: 0 = keep only pixels the lens saw (no empty corners), 1 = keep every recorded pixel
            type: number
            minimum: 0
            maximum: 1
    allOf:
      - if:
          properties: {adapter: {const: synthetic}}
          required: [adapter]
        then:
          required: [seed, episodes, width, height, fps, fovy_deg, duration_s]
        else:
          description: seed, episodes, width, height, fps, fovy_deg, duration_s are synthetic-only keys
          properties:
            seed: {not: {description: synthetic-only key}}
            episodes: {not: {description: synthetic-only key}}
            width: {not: {description: synthetic-only key}}
            height: {not: {description: synthetic-only key}}
            fps: {not: {description: synthetic-only key}}
            fovy_deg: {not: {description: synthetic-only key}}
            duration_s: {not: {description: synthetic-only key}}
      - if:
          properties: {adapter: {const: video}}
          required: [adapter]
        then: {}
        else:
          description: task, intrinsics, distortion, camera_motion, max_duration_s are video-only keys
          properties:
            distortion: {not: {description: video-only key}}
            task: {not: {description: video-only key}}
            intrinsics: {not: {description: video-only key}}
            camera_motion: {not: {description: video-only key}}
            max_duration_s: {not: {description: video-only key}}
      - if:
          properties: {adapter: {const: vitra}}
          required: [adapter]
        then: {}
        else:
          description: videos, undistorted_videos are vitra-only keys
          properties:
            videos: {not: {description: vitra-only key}}
            undistorted_videos: {not: {description: vitra-only key}}
      - if:
          properties: {adapter: {const: egoverse}}
          required: [adapter]
        then: {}
        else:
          description: keypoints_frame, keypoint_order, annotation_end are egoverse-only keys
          properties:
            keypoints_frame: {not: {description: egoverse-only key}}
            keypoint_order: {not: {description: egoverse-only key}}
            annotation_end: {not: {description: egoverse-only key}}

properties:

  workflow:
    description: how the work is cut into jobs
    type: object
    additionalProperties: false
    required: [episodes_per_job]
    properties:
      episodes_per_job:
        description: episodes per job of the per-episode stages (1 = one job per episode)
        $ref: "#/definitions/count"

  sources:
    description: datasets, by name; each a source object
    type: object
    minProperties: 1
    propertyNames:
      pattern: "^[A-Za-z][A-Za-z0-9_]*$"
    additionalProperties:
      $ref: "#/definitions/source"

  robots:
    type: object
    additionalProperties: false
    required: [use, sets]
    properties:
      use:
        description: a set name from `sets` (checked by the loader), or a list of morphology names
        type: [string, array]
        pattern: "^[A-Za-z][A-Za-z0-9_]*$"
        minItems: 1
        uniqueItems: true
        items:
          $ref: "#/definitions/morphology"
      sets:
        description: named morphology sets (App. A.7)
        type: object
        minProperties: 1
        propertyNames:
          pattern: "^[A-Za-z][A-Za-z0-9_]*$"
        additionalProperties:
          $ref: "#/definitions/morphology_list"

  hands:
    type: object
    additionalProperties: false
    required: [estimator, settings, default_fovy_deg, mask_drop_fraction, mask_filter_max_side_px,
               camera_motion, labels, jump_filter, temporal, confirm]
    properties:
      estimator: {$ref: "#/definitions/plugin_name"}
      settings:
        allOf:
          - $ref: "#/definitions/plugin_settings"
          - properties:
              builtin:  # ego2robot.hands.mediapipe_estimator.MediaPipeSettings
                type: object
                additionalProperties: false
                required: [model_complexity, min_detection_confidence, min_tracking_confidence, max_hands,
                           mirrored_input, recover, recover_min_confidence, recover_frames,
                           recover_crop_scale, recover_min_crop_px, recover_rotations, scan_every,
                           scan_tile_fraction]
                properties:
                  model_complexity: {enum: [0, 1]}
                  min_detection_confidence: {$ref: "#/definitions/fraction"}
                  min_tracking_confidence: {$ref: "#/definitions/fraction"}
                  max_hands: {$ref: "#/definitions/count"}
                  mirrored_input: {type: boolean}
                  recover: {type: boolean}
                  recover_min_confidence: {$ref: "#/definitions/fraction"}
                  recover_frames: {$ref: "#/definitions/count"}
                  recover_crop_scale:
                    type: number
                    minimum: 1
                  recover_min_crop_px:
                    type: integer
                    minimum: 16
                  recover_rotations:
                    description: degrees a crop is also tried at when upright finds nothing
                    type: array
                    uniqueItems: true
                    items: {enum: [90, 180, 270]}
                  scan_every: {$ref: "#/definitions/nonnegative_int"}
                  scan_tile_fraction:
                    type: number
                    exclusiveMinimum: 0
                    maximum: 1
              wilor:  # ego2robot.models.wilor
                type: object
                additionalProperties: false
                required: [detection_confidence, rescale_factor]
                properties:
                  weights: {type: [string, "null"]}
                  device: {$ref: "#/definitions/model_device"}
                  dtype: {$ref: "#/definitions/model_dtype"}
                  detection_confidence: {$ref: "#/definitions/fraction"}
                  rescale_factor: {$ref: "#/definitions/positive_number"}
      default_fovy_deg:
        type: number
        minimum: 10
        maximum: 150
      mask_drop_fraction: {$ref: "#/definitions/fraction"}
      mask_filter_max_side_px:
        type: integer
        minimum: 16
      camera_motion:
        type: object
        additionalProperties: false
        required: [max_rotation_deg_per_s]
        properties:
          max_rotation_deg_per_s: {$ref: "#/definitions/positive_number"}
      labels:
        type: object
        additionalProperties: false
        required: [handedness_weight, forearm_weight, break_gap_frames, break_hand_sizes, crossing_hand_sizes]
        properties:
          handedness_weight: {$ref: "#/definitions/nonnegative_number"}
          forearm_weight: {$ref: "#/definitions/nonnegative_number"}
          break_gap_frames: {$ref: "#/definitions/count"}
          break_hand_sizes: {$ref: "#/definitions/positive_number"}
          crossing_hand_sizes: {$ref: "#/definitions/nonnegative_number"}
      jump_filter:
        type: object
        additionalProperties: false
        required: [median_factor, floor_m_per_frame]
        properties:
          median_factor: {$ref: "#/definitions/positive_number"}
          floor_m_per_frame: {$ref: "#/definitions/nonnegative_number"}
      temporal:
        type: object
        additionalProperties: false
        required: [lambda_smooth, lambda_bio, depth_range_m, max_iterations]
        properties:
          lambda_smooth: {$ref: "#/definitions/nonnegative_number"}
          lambda_bio: {$ref: "#/definitions/nonnegative_number"}
          depth_range_m:
            type: array
            minItems: 2
            maxItems: 2
            items: {$ref: "#/definitions/positive_number"}
          max_iterations: {$ref: "#/definitions/count"}
      confirm:
        type: object
        additionalProperties: false
        required: [max_gap_frames, gate_hand_sizes, gate_per_frame, max_size_ratio, min_frames]
        properties:
          max_gap_frames: {$ref: "#/definitions/count"}
          gate_hand_sizes: {$ref: "#/definitions/positive_number"}
          gate_per_frame: {$ref: "#/definitions/nonnegative_number"}
          max_size_ratio: {type: number, minimum: 1}
          min_frames: {$ref: "#/definitions/count"}

  segment:
    type: object
    additionalProperties: false
    required: [method, presplit_s, min_subtask_s, prompt]
    properties:
      method: {enum: [vlm, presplit]}
      presplit_s: {$ref: "#/definitions/positive_number"}
      min_subtask_s: {$ref: "#/definitions/nonnegative_number"}
      prompt: {$ref: "#/definitions/prompt"}

  vlm:
    type: object
    additionalProperties: false
    required: [endpoint, model, api_key_env, timeout_s, max_retries, backoff_s, sample_fps,
               max_image_side_px, temperature, max_tokens, frames_as]
    properties:
      endpoint:
        description: OpenAI-compatible base URL (http or https), or null for no VLM
        oneOf:
          - type: "null"
          - type: string
            pattern: "^https?://"
      model: {$ref: "#/definitions/nonempty_string"}
      frames_as: {enum: [images, video]}
      api_key_env:
        description: name of the environment variable that holds the API key (never the key)
        type: string
        pattern: "^[A-Za-z_][A-Za-z0-9_]*$"
      timeout_s: {$ref: "#/definitions/positive_number"}
      max_retries: {$ref: "#/definitions/nonnegative_int"}
      backoff_s: {$ref: "#/definitions/nonnegative_number"}
      sample_fps:
        type: number
        exclusiveMinimum: 0
        maximum: 60
      max_image_side_px:
        type: integer
        minimum: 32
        maximum: 8192
      temperature:
        type: number
        minimum: 0
        maximum: 2
      max_tokens: {$ref: "#/definitions/count"}

  action:
    type: object
    additionalProperties: false
    required: [virtual_fingertip, min_width_m, min_cross_norm_m, velocity_filter, smoothing, gaps]
    properties:
      virtual_fingertip:
        type: object
        additionalProperties: false
        required: [index_weight, middle_weight]
        properties:
          index_weight: {$ref: "#/definitions/fraction"}
          middle_weight: {$ref: "#/definitions/fraction"}
      min_width_m: {$ref: "#/definitions/nonnegative_number"}
      min_cross_norm_m: {$ref: "#/definitions/nonnegative_number"}
      velocity_filter:
        type: object
        additionalProperties: false
        required: [median_factor, pos_floor_m_per_s, rot_floor_rad_per_s, rounds]
        properties:
          median_factor: {$ref: "#/definitions/positive_number"}
          pos_floor_m_per_s: {$ref: "#/definitions/nonnegative_number"}
          rot_floor_rad_per_s: {$ref: "#/definitions/nonnegative_number"}
          rounds: {$ref: "#/definitions/nonnegative_int"}
      smoothing:
        type: object
        additionalProperties: false
        required: [savgol_window_frames, savgol_order, slerp_sigma_frames, slerp_kernel_frames]
        properties:
          savgol_window_frames: {$ref: "#/definitions/count"}
          savgol_order: {$ref: "#/definitions/nonnegative_int"}
          slerp_sigma_frames: {$ref: "#/definitions/positive_number"}
          slerp_kernel_frames: {$ref: "#/definitions/count"}
      gaps:
        type: object
        additionalProperties: false
        required: [max_interp_frames]
        properties:
          max_interp_frames: {$ref: "#/definitions/nonnegative_int"}

  masks:
    type: object
    additionalProperties: false
    required: [segmenter, settings, text_prompt, anchor, chunk_frames, chunk_overlap_frames,
               person_envelope, calibrate_recorded_hands, postprocess]
    properties:
      segmenter: {$ref: "#/definitions/plugin_name"}
      settings:
        allOf:
          - $ref: "#/definitions/plugin_settings"
          - properties:
              builtin:  # ego2robot.visual.masks.settings.BuiltinSegmenterSettings
                type: object
                additionalProperties: false
                required: [max_side_px, bone_radius_m, wrist_radius_m, entry_halfwidth,
                           background_offsets, motion_weak, motion_strong, colour_bins, colour_prob,
                           grabcut_iterations, passes]
                properties:
                  max_side_px: {$ref: "#/definitions/count"}
                  bone_radius_m: {$ref: "#/definitions/positive_number"}
                  wrist_radius_m: {$ref: "#/definitions/positive_number"}
                  entry_halfwidth: {$ref: "#/definitions/positive_number"}
                  background_offsets:
                    type: array
                    minItems: 1
                    items: {$ref: "#/definitions/count"}
                  motion_weak: {$ref: "#/definitions/positive_number"}
                  motion_strong: {$ref: "#/definitions/positive_number"}
                  colour_bins: {$ref: "#/definitions/count"}
                  colour_prob:
                    type: number
                    exclusiveMinimum: 0
                    maximum: 1
                  grabcut_iterations: {$ref: "#/definitions/count"}
                  passes: {$ref: "#/definitions/count"}
                  person_prior: {type: boolean}
                  prior_seed: {$ref: "#/definitions/fraction"}
                  prior_probable: {$ref: "#/definitions/fraction"}
                  prior_region: {$ref: "#/definitions/fraction"}
                  region_grow: {$ref: "#/definitions/fraction"}
                  prior_min_precision: {$ref: "#/definitions/fraction"}
                  prior_attached: {type: boolean}
                  prior_attached_max_area: {$ref: "#/definitions/fraction"}
                  propagate_frames: {$ref: "#/definitions/nonnegative_int"}
                  lost_hand_carry_frames: {$ref: "#/definitions/nonnegative_int"}
                  shoulder_offset_m: {type: array, items: {type: number}, minItems: 3, maxItems: 3}
                  entry_max_angle_deg: {type: number, exclusiveMinimum: 0, maximum: 180}
                  arm_radius_m: {$ref: "#/definitions/positive_number"}
                  forearm_colour: {type: boolean}
                  forearm_length_m: {$ref: "#/definitions/positive_number"}
                  forearm_colour_min: {$ref: "#/definitions/fraction"}
                  forearm_colour_margin: {$ref: "#/definitions/fraction"}
              sam3:  # ego2robot.models.sam3_video
                type: object
                additionalProperties: false
                properties:
                  checkpoint: {type: [string, "null"]}
                  prompt: {enum: [text, points, text+points]}
                  device: {$ref: "#/definitions/model_device"}
                  dtype: {$ref: "#/definitions/model_dtype"}
      text_prompt: {$ref: "#/definitions/nonempty_string"}
      anchor: {enum: [first, middle, last]}
      chunk_frames: {$ref: "#/definitions/count"}
      chunk_overlap_frames: {$ref: "#/definitions/nonnegative_int"}
      person_envelope:
        type: object
        additionalProperties: false
        required: [enabled, hand_m, grip_m, arm_m, wrist_m, forearm_length_m]
        properties:
          enabled: {type: boolean}
          hand_m: {$ref: "#/definitions/positive_number"}
          grip_m: {$ref: "#/definitions/positive_number"}
          arm_m: {$ref: "#/definitions/positive_number"}
          wrist_m: {$ref: "#/definitions/positive_number"}
          forearm_length_m: {$ref: "#/definitions/positive_number"}
      calibrate_recorded_hands:
        type: object
        additionalProperties: false
        required: [enabled, max_scale_change, max_shift_hand_sizes]
        properties:
          enabled: {type: boolean}
          max_scale_change: {$ref: "#/definitions/positive_number"}
          max_shift_hand_sizes: {$ref: "#/definitions/positive_number"}
      postprocess:
        type: object
        additionalProperties: false
        required: [max_gap_fill_frames, min_area_ratio, median_window_frames, keep_own_pixels,
                   close_kernel_px, close_kernel_shape, temporal_close_frames]
        properties:
          max_gap_fill_frames: {$ref: "#/definitions/nonnegative_int"}
          min_area_ratio: {$ref: "#/definitions/fraction"}
          median_window_frames: {$ref: "#/definitions/count"}
          keep_own_pixels: {type: boolean}
          close_kernel_px: {$ref: "#/definitions/count"}
          close_kernel_shape: {enum: [ellipse, rect, cross]}
          temporal_close_frames: {$ref: "#/definitions/nonnegative_int"}

  inpaint:
    type: object
    additionalProperties: false
    required: [method, block_frames, adjacent_episodes, settings]
    properties:
      method: {$ref: "#/definitions/plugin_name"}
      block_frames: {$ref: "#/definitions/count"}
      adjacent_episodes: {type: boolean}
      settings:
        allOf:
          - $ref: "#/definitions/plugin_settings"
          - properties:
              builtin:  # ego2robot.visual.removal.settings.BuiltinInpainterSettings
                type: object
                additionalProperties: false
                required: [mask_dilation_px, max_offset_frames, min_offset_frames, max_sources,
                           samples_per_pixel, source_margin_px, max_corners, corner_margin_px,
                           ransac_px, min_inliers, spatial_radius_px]
                properties:
                  mask_dilation_px: {$ref: "#/definitions/nonnegative_int"}
                  max_offset_frames: {$ref: "#/definitions/count"}
                  min_offset_frames: {$ref: "#/definitions/count"}
                  max_sources: {$ref: "#/definitions/count"}
                  near_sources: {$ref: "#/definitions/nonnegative_int"}
                  samples_per_pixel: {$ref: "#/definitions/count"}
                  source_margin_px: {$ref: "#/definitions/nonnegative_int"}
                  max_corners: {$ref: "#/definitions/count"}
                  corner_margin_px: {$ref: "#/definitions/nonnegative_int"}
                  ransac_px: {$ref: "#/definitions/positive_number"}
                  ransac_max_iters: {$ref: "#/definitions/count"}
                  max_context_error: {$ref: "#/definitions/nonnegative_number"}
                  min_inliers: {$ref: "#/definitions/count"}
                  spatial_method: {enum: [patchmatch, telea]}
                  spatial_radius_px: {$ref: "#/definitions/nonnegative_int"}
                  patch_radius_px: {$ref: "#/definitions/count"}
                  patch_context_px: {$ref: "#/definitions/count"}
                  spatial_carry: {type: boolean}
                  spatial_guard_px: {$ref: "#/definitions/nonnegative_int"}
                  spatial_seam_px: {$ref: "#/definitions/nonnegative_int"}
                  unmasked_source_max_person: {$ref: "#/definitions/fraction"}
                  flow_refine: {type: boolean}
                  gain_compensation: {type: boolean}
                  context_px: {$ref: "#/definitions/count"}
              propainter:
                type: object
                additionalProperties: false
                required: [fp16, neighbor_length, ref_stride, subvideo_length, mask_dilation,
                           raft_iter, context_frames]
                properties:
                  repo: {type: [string, "null"]}
                  weights: {type: [string, "null"]}
                  device: {$ref: "#/definitions/model_device"}
                  fp16: {type: boolean}
                  neighbor_length: {$ref: "#/definitions/count"}
                  ref_stride: {$ref: "#/definitions/count"}
                  subvideo_length: {$ref: "#/definitions/count"}
                  mask_dilation: {$ref: "#/definitions/nonnegative_int"}
                  raft_iter: {$ref: "#/definitions/count"}
                  context_frames: {$ref: "#/definitions/nonnegative_int"}

  depth:
    type: object
    additionalProperties: false
    required: [estimator, settings, use_sensor_depth]
    properties:
      estimator: {$ref: "#/definitions/plugin_name"}
      settings:
        allOf:
          - $ref: "#/definitions/plugin_settings"
          - properties:
              depth_anything:  # ego2robot.models.depth_anything
                type: object
                additionalProperties: false
                properties:
                  checkpoint: {type: [string, "null"]}
                  device: {$ref: "#/definitions/model_device"}
                  dtype: {$ref: "#/definitions/model_dtype"}
      use_sensor_depth: {type: boolean}

  base_search:
    type: object
    additionalProperties: false
    required: [method, max_keyframes, lateral_reach_fractions, forward_reach_fractions,
               vertical_reach_fractions, pitch_deg, yaw_deg, roll_deg, min_camera_distance_m,
               max_reach_fraction, min_base_distance_m, score_weight, target_rho, ik_iterations,
               ik_threshold, top_k, reach_map]
    properties:
      method: {enum: [fast, exhaustive]}
      max_keyframes: {$ref: "#/definitions/count"}
      lateral_reach_fractions: {$ref: "#/definitions/reach_fraction_list"}
      forward_reach_fractions: {$ref: "#/definitions/reach_fraction_list"}
      vertical_reach_fractions: {$ref: "#/definitions/reach_fraction_list"}
      pitch_deg: {$ref: "#/definitions/angle_list_deg"}
      yaw_deg: {$ref: "#/definitions/angle_list_deg"}
      roll_deg: {$ref: "#/definitions/angle_list_deg"}
      min_camera_distance_m: {$ref: "#/definitions/nonnegative_number"}
      max_reach_fraction:
        type: number
        exclusiveMinimum: 0
        maximum: 1
      min_base_distance_m: {$ref: "#/definitions/nonnegative_number"}
      score_weight: {$ref: "#/definitions/nonnegative_number"}
      target_rho: {$ref: "#/definitions/fraction"}
      ik_iterations: {$ref: "#/definitions/count"}
      ik_threshold: {$ref: "#/definitions/positive_number"}
      top_k: {$ref: "#/definitions/count"}
      reach_map:
        type: object
        additionalProperties: false
        required: [voxel_size_m, orientation_bins, roll_bins, joint_samples, seed]
        properties:
          voxel_size_m:
            type: number
            exclusiveMinimum: 0
            maximum: 1
          orientation_bins: {$ref: "#/definitions/count"}
          roll_bins: {$ref: "#/definitions/count"}
          joint_samples: {$ref: "#/definitions/count"}
          seed: {$ref: "#/definitions/seed"}

  ik:
    type: object
    additionalProperties: false
    required: [solver, damping, position_cost, orientation_cost, posture_cost,
               max_iterations_per_frame, tracking_stall_iterations, tracking_start_iterations,
               position_tolerance_m,
               orientation_tolerance_rad, home_blend]
    properties:
      solver: {enum: [piqp, daqp, quadprog]}
      damping: {$ref: "#/definitions/nonnegative_number"}
      position_cost: {$ref: "#/definitions/nonnegative_number"}
      orientation_cost: {$ref: "#/definitions/nonnegative_number"}
      posture_cost: {$ref: "#/definitions/nonnegative_number"}
      max_iterations_per_frame: {$ref: "#/definitions/count"}
      tracking_stall_iterations: {$ref: "#/definitions/nonnegative_int"}
      tracking_start_iterations: {$ref: "#/definitions/nonnegative_int"}
      position_tolerance_m: {$ref: "#/definitions/positive_number"}
      orientation_tolerance_rad: {$ref: "#/definitions/positive_number"}
      home_blend:
        type: object
        additionalProperties: false
        required: [min_frames, max_frames, pos_weight, rot_weight, pos_step_m, rot_step_deg]
        properties:
          min_frames: {$ref: "#/definitions/count"}
          max_frames: {$ref: "#/definitions/count"}
          pos_weight: {$ref: "#/definitions/nonnegative_number"}
          rot_weight: {$ref: "#/definitions/nonnegative_number"}
          pos_step_m: {$ref: "#/definitions/positive_number"}
          rot_step_deg: {$ref: "#/definitions/positive_number"}

  render:
    type: object
    additionalProperties: false
    required: [robot_model, colour_randomisation, hue_range, saturation_range, value_range, colour_seed,
               hide_groups, znear_m, zfar_m]
    properties:
      robot_model:
        description: "mesh: the real meshes where robots/<name>.yaml has meshes: (docs/robots.md), built-in elsewhere; builtin: primitives for all"
        enum: [mesh, builtin]
      colour_randomisation: {type: boolean}
      hue_range: {$ref: "#/definitions/unit_interval_range"}
      saturation_range: {$ref: "#/definitions/unit_interval_range"}
      value_range: {$ref: "#/definitions/unit_interval_range"}
      colour_seed: {$ref: "#/definitions/seed"}
      hide_groups:
        description: MuJoCo geom groups (0-5) not drawn
        type: array
        uniqueItems: true
        items:
          type: integer
          minimum: 0
          maximum: 5
      znear_m: {$ref: "#/definitions/positive_number"}
      zfar_m: {$ref: "#/definitions/positive_number"}

  composite:
    type: object
    additionalProperties: false
    required: [hand_mask_dilation_kernel_px, hand_mask_dilation_iterations, depth_margin_m]
    properties:
      hand_mask_dilation_kernel_px: {$ref: "#/definitions/count"}
      hand_mask_dilation_iterations: {$ref: "#/definitions/nonnegative_int"}
      depth_margin_m: {$ref: "#/definitions/nonnegative_number"}

  curation:
    type: object
    additionalProperties: false
    required: [l1, person_visible, l2, l3]
    properties:
      l1:
        type: object
        additionalProperties: false
        required: [max_tracking_error_m, min_robot_visible_px, reject_self_collision,
                   max_cross_arm_contacts, max_robot_mask_fraction, erosion_min_run_s,
                   small_gaps_detected, check_person_visible, max_person_fraction]
        properties:
          max_tracking_error_m: {$ref: "#/definitions/positive_number"}
          min_robot_visible_px: {$ref: "#/definitions/nonnegative_int"}
          reject_self_collision: {type: boolean}
          max_cross_arm_contacts: {$ref: "#/definitions/nonnegative_int"}
          max_robot_mask_fraction: {$ref: "#/definitions/fraction"}
          erosion_min_run_s: {$ref: "#/definitions/nonnegative_number"}
          small_gaps_detected: {type: boolean}
          check_person_visible: {type: boolean}
          max_person_fraction: {$ref: "#/definitions/fraction"}
      person_visible:
        type: object
        additionalProperties: false
        required: [model, probability_threshold, robot_margin_fraction, skip_sources]
        properties:
          model: {enum: [general, landscape]}
          probability_threshold: {$ref: "#/definitions/fraction"}
          robot_margin_fraction: {$ref: "#/definitions/fraction"}
          skip_sources:
            type: array
            uniqueItems: true
            items: {$ref: "#/definitions/nonempty_string"}
      l2:
        type: object
        additionalProperties: false
        required: [quantiles, iqr_factor, sudden_change, max_invalid_ratio]
        properties:
          quantiles: {$ref: "#/definitions/unit_interval_range"}
          iqr_factor: {$ref: "#/definitions/nonnegative_number"}
          sudden_change:
            type: object
            additionalProperties: false
            required: [enabled, signals, streams, residual_window_frames, threshold_quantile,
                       threshold_factor]
            properties:
              enabled: {type: boolean}
              signals:
                type: array
                uniqueItems: true
                items: {enum: [residual, acceleration, jerk]}
              streams:
                type: array
                uniqueItems: true
                items: {enum: [state, action]}
              residual_window_frames: {$ref: "#/definitions/count"}
              threshold_quantile: {$ref: "#/definitions/fraction"}
              threshold_factor: {$ref: "#/definitions/positive_number"}
          max_invalid_ratio: {$ref: "#/definitions/fraction"}
      l3:
        type: object
        additionalProperties: false
        required: [enabled, sample_fps, discard_min_confidence, prompt]
        properties:
          enabled: {type: boolean}
          sample_fps:
            type: number
            exclusiveMinimum: 0
            maximum: 60
          discard_min_confidence: {$ref: "#/definitions/fraction"}
          prompt: {$ref: "#/definitions/prompt"}

  export:
    type: object
    additionalProperties: false
    required: [chunks_size, data_files_size_in_mb, video_files_size_in_mb,
               speed_mode, video_codec, pix_fmt, crf, embodiment_prefix, prompt_template,
               min_episode_s, max_join_gap_s]
    properties:
      chunks_size: {$ref: "#/definitions/count"}
      data_files_size_in_mb: {$ref: "#/definitions/positive_number"}
      video_files_size_in_mb: {$ref: "#/definitions/positive_number"}
      speed_mode: {enum: [subsample, retime]}
      video_codec: {enum: [av1, h264]}
      pix_fmt: {enum: [yuv420p]}
      crf:
        type: integer
        minimum: 0
        maximum: 63
      video_max_side_px:
        description: exported video's long side at most this many pixels (null = the composite's size)
        type: ["null", integer]
        minimum: 16
      embodiment_prefix:
        type: string
        pattern: "^[a-z][a-z0-9]*$"
      prompt_template: {$ref: "#/definitions/prompt"}
      min_episode_s:
        description: exported episodes shorter than this many seconds (at the exported rate) are dropped
        type: number
        minimum: 0
      max_join_gap_s:
        description: curated runs at most this many seconds apart (source time) are one exported episode
        type: number
        minimum: 0

  mix:
    type: object
    additionalProperties: false
    required: [ratios, robot_datasets, total_frames, within_group_weighting]
    properties:
      ratios:
        type: array
        minItems: 1
        items:
          type: object
          additionalProperties: false
          required: [name, ego2robot, robot]
          properties:
            name:
              type: string
              pattern: "^[A-Za-z][A-Za-z0-9_]*$"
            ego2robot: {$ref: "#/definitions/nonnegative_number"}
            robot: {$ref: "#/definitions/nonnegative_number"}
      robot_datasets:
        type: array
        items:
          type: object
          additionalProperties: false
          required: [name, location, hours]
          properties:
            name:
              type: string
              pattern: "^[A-Za-z][A-Za-z0-9_]*$"
            location: {$ref: "#/definitions/nonempty_string"}
            hours: {$ref: "#/definitions/positive_number"}
            frames: {$ref: "#/definitions/count"}
      total_frames: {$ref: "#/definitions/count"}
      within_group_weighting: {enum: [hours, frames, uniform]}
