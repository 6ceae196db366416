name: xarm7
display_name: UFACTORY xArm 7
arms: 1                  # 2 only for aloha_agilex
dof: 7                   # arm joints per arm, gripper excluded
gripper:
  stroke_mm: [0, 85]     # min and max pad-to-pad opening, Table 3
  tcp_offset_m: 0.240    # xArm Gripper (TCP 0.172 m) plus a sensor/adapter stack: flange to pad centre (tuned, long: with the published DH, Table 3 reach needs >= 0.23 m)
  jaw_axis: y
reach_m: 1.290           # Table 3 (largest TCP distance from the base origin over the joint limits)
kinematics_source: "UFACTORY xArm User Manual and UFACTORY support article 'Kinematic and Dynamic Parameters of xArm 7': xArm 7 modified Denavit–Hartenberg parameters and joint ranges"
mjcf: mjcf/xarm7.xml         # generated from this file by `ego2robot build-robots`
meshes:                  # the real robot's meshes and materials (docs/robots.md)
  package: robosuite
  licence: MIT
  arm: robosuite/models/assets/robots/xarm7/robot.xml
  gripper: robosuite/models/assets/grippers/xarm7_gripper.xml
  mount_offset_m: 0.115  # the xArm Gripper's fingertips end 0.105 m short of tcp_offset_m (0.240, tuned to Table 3): it sits on the adapter stack that offset counts, fingertips 13 mm past the TCP
  mount_radius_m: 0.037
  mjcf: mjcf/xarm7_mesh.xml
kinematics:                # UFACTORY, Kinematic and Dynamic Parameters of xArm 7, modified DH: [a m, d m, alpha deg, theta0 deg]
  dh:
    convention: modified
    rows:
      - [0.0, 0.267, 0, 0]
      - [0.0, 0.0, -90, 0]
      - [0.0, 0.293, 90, 0]
      - [0.0525, 0.0, 90, 0]
      - [0.0775, 0.3425, 90, 0]
      - [0.0, 0.0, 90, 0]
      - [0.076, 0.0, -90, 0]
  range_deg: [[-360, 360], [-118, 120], [-360, 360], [-11, 225], [-360, 360], [-97, 180], [-360, 360]]   # xArm 7 joint ranges
  flange: {xyz: [0, 0, 0.097], rpy: [0, 0, 0]}   # d7 = 0.097 m from joint 7 to the tool flange
home_deg: [0, -10, 0, 70, 0, 80, 0]   # upper arm leaning back 10°, elbow bent, gripper pointing down (q = 0 is the folded pose of the published DH)
visual:
  link_radius_m: [0.06, 0.06, 0.055, 0.05, 0.045, 0.045, 0.04]
  colors: {link: [0.92, 0.92, 0.91], joint: [0.10, 0.10, 0.11], base: [0.85, 0.85, 0.85], gripper: [0.80, 0.80, 0.80], pads: [0.08, 0.08, 0.08]}
