name: viperx
display_name: Trossen Robotics ViperX 300 6DOF
arms: 1                  # 2 only for aloha_agilex
dof: 6                   # arm joints per arm, gripper excluded
gripper:
  stroke_mm: [15, 87]    # min and max pad-to-pad opening, Table 3
  tcp_offset_m: 0.0655   # ee_arm (flange) → finger pad centre; Interbotix ee_gripper is 0.064–0.070 m past ee_arm (tuned so the measured reach lands on Table 3)
  jaw_axis: y
reach_m: 0.911           # Table 3 (largest TCP distance from the base origin over the joint limits)
kinematics_source: "Trossen Robotics ViperX 300 6DOF specifications (Interbotix X-Series arm documentation and interbotix_xsarm_descriptions vx300s): link dimensions and joint limits"
mjcf: mjcf/viperx.xml    # generated from this file by `ego2robot build-robots`
meshes:                  # the real robot's meshes and materials (docs/robots.md)
  package: gym-aloha
  licence: Apache-2.0
  arm: gym_aloha/assets/vx300s_left.xml
  hand: vx300s_left/gripper_link
  visual: all
  mjcf: mjcf/viperx_mesh.xml
# Joint origins of the vx300s (Interbotix X-Series description; consistent with the PoE M/Slist on
# Trossen's vx300s specification page): waist z 0.079, shoulder z 0.04805, elbow x 0.05955 z 0.3,
# forearm_roll x 0.2, wrist_angle x 0.1, wrist_rotate x 0.069744, ee_arm x 0.042825.
# Limits: Trossen's "Default Joint Limits" table (firmware), degrees.
kinematics:
  joints:
    - {xyz: [0, 0, 0.079], axis: [0, 0, 1], range_deg: [-180, 180]}        # waist
    - {xyz: [0, 0, 0.04805], axis: [0, 1, 0], range_deg: [-101, 101]}      # shoulder
    - {xyz: [0.05955, 0, 0.3], axis: [0, 1, 0], range_deg: [-101, 92]}     # elbow
    - {xyz: [0.2, 0, 0], axis: [1, 0, 0], range_deg: [-180, 180]}          # forearm_roll
    - {xyz: [0.1, 0, 0], axis: [0, 1, 0], range_deg: [-107, 130]}          # wrist_angle
    - {xyz: [0.069744, 0, 0], axis: [1, 0, 0], range_deg: [-180, 180]}     # wrist_rotate
  flange: {xyz: [0.042825, 0, 0], rpy: [0, 1.5707963, 0]}   # ee_arm; pitch +90° turns the flange z onto the arm's x (approach)
home_deg: [0, -15, 25, 0, 50, 0]   # upper arm near vertical, forearm forward, gripper pitched down
visual:
  link_radius_m: [0.035, 0.032, 0.028, 0.026, 0.024, 0.022]
  colors: {link: [0.07, 0.07, 0.08], joint: [0.24, 0.24, 0.26], base: [0.06, 0.06, 0.07], gripper: [0.09, 0.09, 0.10], pads: [0.30, 0.30, 0.32]}
