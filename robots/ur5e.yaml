name: ur5e
display_name: Universal Robots UR5e
arms: 1                  # 2 only for aloha_agilex
dof: 6                   # arm joints per arm, gripper excluded
gripper:
  stroke_mm: [0, 85]     # min and max pad-to-pad opening, Table 3
  tcp_offset_m: 0.130    # Robotiq 2F-85-class parallel gripper: flange to pad centre (tuned within a plausible gripper length so the measured reach lands on Table 3)
  jaw_axis: y
reach_m: 1.236           # Table 3 (largest TCP distance from the base origin over the joint limits)
kinematics_source: "Universal Robots, 'DH parameters for calculations of kinematics and dynamics': UR5e, and the UR5e technical specifications (joint ranges)"
mjcf: mjcf/ur5e.xml      # generated from this file by `ego2robot build-robots`
meshes:                  # the real robot's meshes and materials (docs/robots.md)
  package: robosuite
  licence: MIT
  arm: robosuite/models/assets/robots/ur5e/robot.xml
  gripper: robosuite/models/assets/grippers/robotiq_gripper_85.xml
  mjcf: mjcf/ur5e_mesh.xml
kinematics:              # Universal Robots DH page, UR5e, classic (standard) DH: [a m, d m, alpha deg, theta0 deg]
  dh:
    convention: standard
    rows:
      - [0.0, 0.1625, 90, 0]
      - [-0.425, 0.0, 0, 0]
      - [-0.3922, 0.0, 0, 0]
      - [0.0, 0.1333, 90, 0]
      - [0.0, 0.0997, -90, 0]
      - [0.0, 0.0996, 0, 0]
  range_deg: [[-360, 360], [-360, 360], [-360, 360], [-360, 360], [-360, 360], [-360, 360]]   # UR5e technical specifications: ±360° on every joint
  flange: {xyz: [0, 0, 0], rpy: [0, 0, 0]}   # the DH frame 6 is the tool flange (d6 along its z)
home_deg: [0, -90, 90, -90, -90, 0]   # upper arm up, forearm forward, tool pointing down
visual:
  link_radius_m: [0.062, 0.062, 0.05, 0.045, 0.045, 0.042]
  colors: {link: [0.80, 0.81, 0.82], joint: [0.36, 0.62, 0.84], base: [0.72, 0.73, 0.75], gripper: [0.18, 0.18, 0.20], pads: [0.08, 0.08, 0.08]}
