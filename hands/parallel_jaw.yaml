# A simple parallel-jaw gripper: the paper's "two-finger" baseline, through the same hand API.
#
# Wrist frame as for every hand: origin at the arm flange face, +z toward the fingertips, +x the
# palm normal, +y = z x x. The jaws slide along y; the "thumb" (grasp frame -y side) is the left
# jaw. The palm is a box with rims rounded by capsules (radius = half its thickness) so that the
# sphere cover stays within 2 mm of the geometry. Device units are the jaw opening in metres.
name: parallel_jaw
description: Parallel-jaw gripper, one prismatic actuator, 0-0.11 m opening (object widths up to 0.10 m with clearance)
mass: 0.9
width_range: [0.0, 0.10]
clearance: 0.01
closing_overlap: 0.01
max_grip_force: 40.0
symmetric: true

links:
  - name: flange
    mass: 0.2
    capsules: [{a: [0, 0, -0.03], b: [0, 0, 0.0], radius: 0.025}]
  - name: palm
    mass: 0.5
    boxes: [{center: [0, 0, 0.045], half_extents: [0.015, 0.055, 0.015]}]
    capsules:
      - {a: [0, -0.055, 0.03], b: [0, -0.055, 0.06], radius: 0.015}
      - {a: [0, 0.055, 0.03], b: [0, 0.055, 0.06], radius: 0.015}
      - {a: [0, -0.055, 0.03], b: [0, 0.055, 0.03], radius: 0.015}
      - {a: [0, -0.055, 0.06], b: [0, 0.055, 0.06], radius: 0.015}
  - name: left_jaw
    mass: 0.1
    capsules: [{a: [0, 0, 0], b: [0, 0, 0.045], radius: 0.008}]
  - name: right_jaw
    mass: 0.1
    capsules: [{a: [0, 0, 0], b: [0, 0, 0.045], radius: 0.008}]

joints:
  # Each jaw moves outward by q (m); at q = 0 the pads touch.
  - name: left_jaw_joint
    type: prismatic
    parent: palm
    child: left_jaw
    origin: {xyz: [0, -0.008, 0.075]}
    axis: [0, -1, 0]
    limits: [0, 0.055]
    open: 0.055
  - name: right_jaw_joint
    type: prismatic
    parent: palm
    child: right_jaw
    origin: {xyz: [0, 0.008, 0.075]}
    axis: [0, 1, 0]
    limits: [0, 0.055]
    open: 0.055
    mimic: {joint: left_jaw_joint}

actuators:
  - {name: jaw, joint: left_jaw_joint, range: [0.0, 0.11], open_value: 0.11, max_speed: 0.05, max_force: 40.0}

fingers:
  - name: left
    links: [left_jaw]
    contacts: [{link: left_jaw, point: [0, 0, 0.04], pad: 0.008}]
  - name: right
    links: [right_jaw]
    contacts: [{link: right_jaw, point: [0, 0, 0.04], pad: 0.008}]

grasp_types:
  - {name: parallel, fingers: [left, right], wrap: 0, approach_angle: 0.0}
