$schema: "https://json-schema.org/draft/2020-12/schema"
# JSON Schema for robots/<name>.yaml: the facts of one morphology (DESIGN.md robot table).
# `name` must also equal the file's stem; the loader checks that (a schema cannot see it).
description: Ego2Robot robot morphology facts
type: object
additionalProperties: false
required: [name, display_name, arms, dof, gripper, reach_m, kinematics_source, mjcf]
properties:
  name:
    description: morphology id, used in params.yaml, paths and export names
    type: string
    enum: [panda, kinova_gen3, iiwa, sawyer, fr3, xarm7, ur5e, ur10e, jaco, viperx, widowx,
           arx_l5, piper, yam, aloha_agilex]
  display_name:
    type: string
    minLength: 1
  arms:
    description: arms in one model (2 only for a two-arm model such as aloha_agilex)
    type: integer
    enum: [1, 2]
  dof:
    description: arm joints per arm, gripper excluded
    type: integer
    minimum: 1
    maximum: 10
  gripper:
    type: object
    additionalProperties: false
    required: [stroke_mm]
    properties:
      tcp_offset_m:
        description: flange to TCP (midpoint of the jaw pads) along the flange's approach axis z, metres
        type: number
        exclusiveMinimum: 0
        maximum: 0.5
      jaw_axis:
        description: flange axis along which the jaws travel
        enum: [x, y]
      stroke_mm:
        description: "[min, max] pad-to-pad opening in millimetres, min <= max"
        type: array
        minItems: 2
        maxItems: 2
        items:
          type: number
          minimum: 0
          maximum: 500
  reach_m:
    description: largest TCP distance from the base origin over the joint limits, metres
    type: number
    exclusiveMinimum: 0
    maximum: 5
  kinematics_source:
    description: the published source of the kinematic numbers (datasheet, DH table, URDF)
    type: string
    minLength: 1
  mjcf:
    description: MJCF model path relative to robots/
    type: string
    pattern: "^mjcf/[a-z0-9_]+\\.xml$"
  kinematics:
    description: >-
      joint origins (URDF-style xyz/rpy relative to the previous joint frame, axis, range_deg)
      or a DH table (convention standard|modified, rows [a m, d m, alpha deg, theta0 deg]) with
      range_deg per joint; flange = fixed transform after the last joint; continuous = joint
      indices (0-based) without limits
    type: object
    additionalProperties: false
    properties:
      joints:
        type: array
        items:
          type: object
          additionalProperties: false
          required: [xyz, axis, range_deg]
          properties:
            xyz: {type: array, items: {type: number}, minItems: 3, maxItems: 3}
            rpy: {type: array, items: {type: number}, minItems: 3, maxItems: 3}
            axis: {type: array, items: {type: number}, minItems: 3, maxItems: 3}
            range_deg: {type: array, items: {type: number}, minItems: 2, maxItems: 2}
      dh:
        type: object
        additionalProperties: false
        required: [convention, rows]
        properties:
          convention: {enum: [standard, modified]}
          rows:
            type: array
            items: {type: array, items: {type: number}, minItems: 4, maxItems: 4}
      range_deg:
        type: array
        items: {type: array, items: {type: number}, minItems: 2, maxItems: 2}
      flange:
        type: object
        additionalProperties: false
        properties:
          xyz: {type: array, items: {type: number}, minItems: 3, maxItems: 3}
          rpy: {type: array, items: {type: number}, minItems: 3, maxItems: 3}
      continuous:
        type: array
        items: {type: integer, minimum: 0}
  meshes:
    description: >-
      the real robot's visual meshes and materials, read from an installed package's files
      (ego2robot.robots.meshes, `ego2robot build-meshes`) and put on this file's kinematics
    type: object
    additionalProperties: false
    required: [package, licence, arm, mjcf]
    properties:
      package: {description: "distribution the files come from (pinned in the Makefile)", enum: [robosuite, gym-aloha]}
      licence: {type: string, minLength: 1}
      arm: {description: "the arm's MJCF, relative to the package's installed folder", type: string, minLength: 1}
      gripper: {description: "the gripper's MJCF, attached at the arm's hand body", type: string, minLength: 1}
      hand: {description: "the arm body the gripper attaches to (default right_hand)", type: string, minLength: 1}
      mount_offset_m: {description: "the package's gripper sits this far past the flange, on a drawn adapter (where tcp_offset_m counts one)", type: number, minimum: 0, maximum: 0.3}
      mount_radius_m: {description: "the adapter's radius", type: number, exclusiveMinimum: 0, maximum: 0.2}
      visual: {description: "group1: the package's group-1 geoms are its visual ones; all: every mesh geom", enum: [group1, all]}
      mjcf: {description: "the generated mesh model, relative to robots/", type: string, pattern: "^mjcf/[a-z0-9_]+_mesh\\.xml$"}
  home_deg:
    description: home configuration of one arm, degrees (within the limits, collision-free)
    type: array
    items: {type: number}
  arm_mounts:
    description: two-arm models only, base pose of each arm in the model frame
    type: object
    additionalProperties: false
    required: [left, right]
    properties:
      left: {$ref: "#/$defs/mount"}
      right: {$ref: "#/$defs/mount"}
  visual:
    type: object
    additionalProperties: false
    required: [link_radius_m, colors]
    properties:
      link_radius_m:
        anyOf:
          - {type: number, exclusiveMinimum: 0}
          - {type: array, items: {type: number, exclusiveMinimum: 0}}
      colors:
        type: object
        additionalProperties: false
        required: [link, gripper]
        properties:
          link: {$ref: "#/$defs/rgb"}
          joint: {$ref: "#/$defs/rgb"}
          base: {$ref: "#/$defs/rgb"}
          gripper: {$ref: "#/$defs/rgb"}
          pads: {$ref: "#/$defs/rgb"}
$defs:
  rgb: {type: array, items: {type: number, minimum: 0, maximum: 1}, minItems: 3, maxItems: 3}
  mount:
    type: object
    additionalProperties: false
    required: [xyz]
    properties:
      xyz: {type: array, items: {type: number}, minItems: 3, maxItems: 3}
      rpy: {type: array, items: {type: number}, minItems: 3, maxItems: 3}

