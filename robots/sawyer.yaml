name: sawyer
display_name: Rethink Robotics Sawyer
arms: 1                  # 2 only for aloha_agilex
dof: 7                   # arm joints per arm, gripper excluded
gripper:
  stroke_mm: [14, 79]    # min and max pad-to-pad opening, Table 3
  tcp_offset_m: 0.095    # Rethink electric parallel gripper: flange to pad centre (tuned within a plausible gripper length so the measured reach lands on Table 3)
  jaw_axis: y
reach_m: 1.420           # Table 3 (largest TCP distance from the base origin over the joint limits)
kinematics_source: "Rethink Robotics Sawyer product specification and the published sawyer_description URDF (RethinkRobotics/sawyer_robot): joint origins, axes and limits"
mjcf: mjcf/sawyer.xml        # generated from this file by `ego2robot build-robots`
meshes:                  # the real robot's meshes and materials (docs/robots.md)
  package: robosuite
  licence: MIT
  arm: robosuite/models/assets/robots/sawyer/robot.xml
  gripper: robosuite/models/assets/grippers/rethink_gripper.xml
  mjcf: mjcf/sawyer_mesh.xml
kinematics:                # sawyer_description (RethinkRobotics/sawyer_robot): right_j0 … right_j6 origins (xyz m, rpy rad) and limits
  joints:
    - {xyz: [0, 0, 0.08], rpy: [0, 0, 0], axis: [0, 0, 1], range_deg: [-174.77, 174.77]}                    # right_j0 ±3.0503 rad
    - {xyz: [0.081, 0.05, 0.237], rpy: [-1.570796, 1.570796, 0], axis: [0, 0, 1], range_deg: [-218.27, 130.27]}  # right_j1 −3.8095…2.2736 rad
    - {xyz: [0, -0.14, 0.1425], rpy: [1.570796, 0, 0], axis: [0, 0, 1], range_deg: [-174.33, 174.33]}        # right_j2 ±3.0426 rad
    - {xyz: [0, -0.042, 0.26], rpy: [-1.570796, 0, 0], axis: [0, 0, 1], range_deg: [-174.40, 174.40]}        # right_j3 ±3.0439 rad
    - {xyz: [0, -0.125, -0.1265], rpy: [1.570796, 0, 0], axis: [0, 0, 1], range_deg: [-170.52, 170.52]}      # right_j4 ±2.9761 rad
    - {xyz: [0, 0.031, 0.275], rpy: [-1.570796, 0, 0], axis: [0, 0, 1], range_deg: [-170.52, 170.52]}        # right_j5 ±2.9761 rad
    - {xyz: [0, -0.11, 0.1053], rpy: [-1.570796, -0.17453, 3.1416], axis: [0, 0, 1], range_deg: [-270, 270]} # right_j6 ±4.7124 rad (10° wrist tilt)
  flange: {xyz: [0, 0, 0.0245], rpy: [0, 0, 1.570796]}   # right_l6 → right_hand (the tool flange)
home_deg: [0, -67.6, 0, 124.9, 0, 32.7, 90]   # close to Intera's neutral pose (j1 −1.18, j3 2.18, j5 0.57 rad)
visual:
  link_radius_m: [0.075, 0.07, 0.06, 0.055, 0.05, 0.045, 0.04]
  colors: {link: [0.62, 0.07, 0.07], joint: [0.18, 0.18, 0.19], base: [0.12, 0.12, 0.13], gripper: [0.20, 0.20, 0.21], pads: [0.05, 0.05, 0.05]}
