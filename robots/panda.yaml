name: panda
display_name: Franka Emika Panda
arms: 1                  # 2 only for aloha_agilex
dof: 7                   # arm joints per arm, gripper excluded
gripper:
  stroke_mm: [0, 80]     # min and max pad-to-pad opening, Table 3
  tcp_offset_m: 0.1034   # Franka Hand: flange to the fingertip centre
  jaw_axis: y
reach_m: 1.272           # Table 3 (largest TCP distance from the base origin over the joint limits)
kinematics_source: "Franka Control Interface (FCI) documentation, Robot and interface specifications: Denavit–Hartenberg parameters and joint limits of the Panda"
mjcf: mjcf/panda.xml     # generated from this file by `ego2robot build-robots`
meshes:                  # the real robot's meshes and materials (docs/robots.md)
  package: robosuite
  licence: MIT
  arm: robosuite/models/assets/robots/panda/robot.xml
  gripper: robosuite/models/assets/grippers/panda_gripper.xml
  mjcf: mjcf/panda_mesh.xml
kinematics:                # Franka FCI docs, modified (Craig) DH: [a m, d m, alpha deg, theta0 deg]
  dh:
    convention: modified
    rows:
      - [0.0, 0.333, 0, 0]
      - [0.0, 0.0, -90, 0]
      - [0.0, 0.316, 90, 0]
      - [0.0825, 0.0, 90, 0]
      - [-0.0825, 0.384, -90, 0]
      - [0.0, 0.0, 90, 0]
      - [0.088, 0.0, 90, 0]
  range_deg: [[-166, 166], [-101, 101], [-166, 166], [-176, -4], [-166, 166], [-1, 215], [-166, 166]]
  flange: {xyz: [0, 0, 0.107], rpy: [0, 0, -0.785398]}   # flange d = 0.107 m; the hand is mounted at −45° about z
home_deg: [0, -45, 0, -135, 0, 90, 45]
visual:
  link_radius_m: [0.06, 0.06, 0.055, 0.055, 0.05, 0.045, 0.04]
  colors: {link: [0.93, 0.93, 0.92], joint: [0.93, 0.93, 0.92], base: [0.93, 0.93, 0.92], gripper: [0.93, 0.93, 0.92], pads: [0.12, 0.12, 0.12]}
