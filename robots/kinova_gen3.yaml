name: kinova_gen3
display_name: Kinova Gen3 (7-DOF)
arms: 1                  # 2 only for aloha_agilex
dof: 7                   # arm joints per arm, gripper excluded
gripper:
  stroke_mm: [0, 85]     # min and max pad-to-pad opening, Table 3
  tcp_offset_m: 0.150    # Robotiq 2F-85 on the Gen3 interface module: flange to pad centre
  jaw_axis: y
reach_m: 1.337           # Table 3 (largest TCP distance from the base origin over the joint limits)
kinematics_source: "Kinova Gen3 Ultra lightweight robot User Guide: classic Denavit–Hartenberg parameters and joint limits (7-DOF)"
mjcf: mjcf/kinova_gen3.xml   # generated from this file by `ego2robot build-robots`
meshes:                  # the real robot's meshes and materials (docs/robots.md)
  package: robosuite
  licence: MIT
  arm: robosuite/models/assets/robots/kinova3/robot.xml
  gripper: robosuite/models/assets/grippers/robotiq_gripper_85.xml
  mjcf: mjcf/kinova_gen3_mesh.xml
# Kinova Gen3 User Guide, 7-DOF classic DH [a m, d m, alpha, theta]:
#   base (0, 0, 180°, 0) · 1 (0, -(0.1564+0.1284), 90°, q1) · 2 (0, -(0.0054+0.0064), 90°, q2+180°)
#   3 (0, -(0.2104+0.2104), 90°, q3+180°) · 4 (0, -(0.0064+0.0064), 90°, q4+180°)
#   5 (0, -(0.2084+0.1059), 90°, q5+180°) · 6 (0, 0, 90°, q6+180°) · 7 = interface (0, -(0.1059+0.0615), 180°, q7+180°)
# Written as joint origins (each DH link transform Tz(d) Rx(alpha), then the next joint's Rz(theta0)) so the base
# row's 180° flip can be kept; the roll joints 1, 3, 5, 7 are slid along their own axes to the actuator positions the
# guide's d sums give (0.1564, 0.2104, 0.2084, 0.1059), which leaves the kinematics unchanged. rpy in radians.
kinematics:
  joints:
    - {xyz: [0, 0, 0.1564], rpy: [3.141593, 0, 0], axis: [0, 0, 1], range_deg: [-180, 180]}           # continuous
    - {xyz: [0, 0, -0.1284], rpy: [-1.570796, 0, 3.141593], axis: [0, 0, 1], range_deg: [-128.9, 128.9]}
    - {xyz: [0, 0.2104, -0.0118], rpy: [-1.570796, 0, 3.141593], axis: [0, 0, 1], range_deg: [-180, 180]}  # continuous
    - {xyz: [0, 0, -0.2104], rpy: [-1.570796, 0, 3.141593], axis: [0, 0, 1], range_deg: [-147.8, 147.8]}
    - {xyz: [0, 0.2084, -0.0128], rpy: [-1.570796, 0, 3.141593], axis: [0, 0, 1], range_deg: [-180, 180]}  # continuous
    - {xyz: [0, 0, -0.1059], rpy: [-1.570796, 0, 3.141593], axis: [0, 0, 1], range_deg: [-120.3, 120.3]}
    - {xyz: [0, 0.1059, 0], rpy: [-1.570796, 0, 3.141593], axis: [0, 0, 1], range_deg: [-180, 180]}        # continuous
  flange: {xyz: [0, 0, -0.0615], rpy: [3.141593, 0, 0]}   # interface module: 0.0615 beyond actuator 7, flipped so +z points out of the tool
  continuous: [0, 2, 4, 6]   # user guide: joints 1, 3, 5, 7 turn without limit; 2 ±128.9°, 4 ±147.8°, 6 ±120.3°
home_deg: [0, 15, 0, 130, 0, -55, -90]   # the user guide's "Home" (0, 15, 180, 230, 0, 55, 90) with joint 3 at 0 instead of 180° (same TCP pose up to the 25 mm lateral offsets), so no continuous joint starts at ±180°
visual:
  link_radius_m: [0.05, 0.05, 0.045, 0.045, 0.038, 0.038, 0.035]
  colors: {link: [0.22, 0.22, 0.24], joint: [0.07, 0.07, 0.08], base: [0.16, 0.16, 0.17], gripper: [0.12, 0.12, 0.13], pads: [0.55, 0.55, 0.57]}
