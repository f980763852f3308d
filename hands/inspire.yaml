# Inspire RH56DFX right hand (docs/design.md §6). Public facts: dexsuite dex-urdf inspire_hand_right.
#
# Wrist frame: origin at the arm flange face, +z from the wrist toward the fingertips, +x the palm
# normal (fingers curl toward +x), +y = z x x (toward the thumb's side of the palm). Metres, rad.
# The palm is a box with rounded rims (a 25 mm-thick slab, 80 x 90 mm overall): one box plus four
# rim capsules of radius = half the thickness. Rounded edges match the real palm shell and let a
# sphere cover stay within 2 mm of the hand (a sharp-edged box cannot, with ~100 spheres).
name: inspire
description: Inspire RH56DFX right hand, 6 actuators, 12 joints (6 coupled), about 0.5 kg
mass: 0.5
width_range: [0.0, 0.10]
clearance: 0.01
closing_overlap: 0.05
max_grip_force: 10.0
thumb_rotation_joint: thumb_yaw_joint

links:
  # The arm flange and the hand's wrist adapter: the arm collides too.
  - name: wrist
    mass: 0.1
    capsules: [{a: [0, 0, -0.045], b: [0, 0, -0.005], radius: 0.025}]
  - name: palm
    mass: 0.2
    boxes: [{center: [0, 0, 0.065], half_extents: [0.0125, 0.0275, 0.0325]}]
    capsules:
      - {a: [0, -0.0275, 0.0325], b: [0, -0.0275, 0.0975], radius: 0.0125}
      - {a: [0, 0.0275, 0.0325], b: [0, 0.0275, 0.0975], radius: 0.0125}
      - {a: [0, -0.0275, 0.0325], b: [0, 0.0275, 0.0325], radius: 0.0125}
      - {a: [0, -0.0275, 0.0975], b: [0, 0.0275, 0.0975], radius: 0.0125}
  - name: thumb_base
    mass: 0.02
    capsules: [{a: [0, 0, 0], b: [0, 0.012, 0.010], radius: 0.009}]
  - name: thumb_proximal
    mass: 0.03
    capsules: [{a: [0, 0, 0], b: [0, 0, 0.056], radius: 0.009}]
  - name: thumb_intermediate
    mass: 0.01
    capsules: [{a: [0, 0, 0], b: [0, 0, 0.0227], radius: 0.0085}]
  - name: thumb_distal
    mass: 0.01
    capsules: [{a: [0, 0, 0], b: [0, 0, 0.0161], radius: 0.0085}]
  - name: index_proximal
    mass: 0.015
    capsules: [{a: [0, 0, 0], b: [0, 0, 0.0321], radius: 0.0075}]
  - name: index_intermediate
    mass: 0.015
    capsules: [{a: [0, 0, 0], b: [0, 0, 0.0375], radius: 0.0075}]
  - name: middle_proximal
    mass: 0.015
    capsules: [{a: [0, 0, 0], b: [0, 0, 0.0321], radius: 0.0075}]
  - name: middle_intermediate
    mass: 0.015
    capsules: [{a: [0, 0, 0], b: [0, 0, 0.0405], radius: 0.0075}]
  - name: ring_proximal
    mass: 0.015
    capsules: [{a: [0, 0, 0], b: [0, 0, 0.0321], radius: 0.0075}]
  - name: ring_intermediate
    mass: 0.015
    capsules: [{a: [0, 0, 0], b: [0, 0, 0.0375], radius: 0.0075}]
  - name: little_proximal
    mass: 0.015
    capsules: [{a: [0, 0, 0], b: [0, 0, 0.0321], radius: 0.0075}]
  - name: little_intermediate
    mass: 0.015
    capsules: [{a: [0, 0, 0], b: [0, 0, 0.0295], radius: 0.0075}]

joints:
  # Thumb: yaw about -z swings it from beside the palm (0) to opposing the fingers (1.308).
  - name: thumb_yaw_joint
    parent: palm
    child: thumb_base
    origin: {xyz: [0.012, 0.030, 0.040]}
    axis: [0, 0, -1]
    limits: [0, 1.308]
    open: 0
  # The pitch frame's +z runs along the thumb, +x is the way it bends (toward the fingers).
  - name: thumb_pitch_joint
    parent: thumb_base
    child: thumb_proximal
    origin: {xyz: [0, 0.012, 0.010], rpy: [-0.2032, -0.9685, -1.8336]}
    axis: [0, 1, 0]
    limits: [0, 0.6]
    open: 0
  - name: thumb_intermediate_joint
    parent: thumb_proximal
    child: thumb_intermediate
    origin: {xyz: [0, 0, 0.056]}
    axis: [0, 1, 0]
    limits: [0, 0.8]
    open: 0
    mimic: {joint: thumb_pitch_joint, multiplier: 1.334}
  - name: thumb_distal_joint
    parent: thumb_intermediate
    child: thumb_distal
    origin: {xyz: [0, 0, 0.0227]}
    axis: [0, 1, 0]
    limits: [0, 0.4]
    open: 0
    mimic: {joint: thumb_pitch_joint, multiplier: 0.667}
  - name: index_proximal_joint
    parent: palm
    child: index_proximal
    origin: {xyz: [0, 0.0285, 0.105]}
    axis: [0, 1, 0]
    limits: [0, 1.47]
    open: 0
  - name: index_intermediate_joint
    parent: index_proximal
    child: index_intermediate
    origin: {xyz: [0, 0, 0.0321]}
    axis: [0, 1, 0]
    limits: [0, 1.5186]
    open: 0
    mimic: {joint: index_proximal_joint, multiplier: 1.06399, offset: -0.04545}
  - name: middle_proximal_joint
    parent: palm
    child: middle_proximal
    origin: {xyz: [0, 0.0095, 0.105]}
    axis: [0, 1, 0]
    limits: [0, 1.47]
    open: 0
  - name: middle_intermediate_joint
    parent: middle_proximal
    child: middle_intermediate
    origin: {xyz: [0, 0, 0.0321]}
    axis: [0, 1, 0]
    limits: [0, 1.5186]
    open: 0
    mimic: {joint: middle_proximal_joint, multiplier: 1.06399, offset: -0.04545}
  - name: ring_proximal_joint
    parent: palm
    child: ring_proximal
    origin: {xyz: [0, -0.0095, 0.105]}
    axis: [0, 1, 0]
    limits: [0, 1.47]
    open: 0
  - name: ring_intermediate_joint
    parent: ring_proximal
    child: ring_intermediate
    origin: {xyz: [0, 0, 0.0321]}
    axis: [0, 1, 0]
    limits: [0, 1.5186]
    open: 0
    mimic: {joint: ring_proximal_joint, multiplier: 1.06399, offset: -0.04545}
  - name: little_proximal_joint
    parent: palm
    child: little_proximal
    origin: {xyz: [0, -0.0285, 0.105]}
    axis: [0, 1, 0]
    limits: [0, 1.47]
    open: 0
  - name: little_intermediate_joint
    parent: little_proximal
    child: little_intermediate
    origin: {xyz: [0, 0, 0.0321]}
    axis: [0, 1, 0]
    limits: [0, 1.5186]
    open: 0
    mimic: {joint: little_proximal_joint, multiplier: 1.06399, offset: -0.04545}

# Device order of the RH56DFX registers; 0..1000 with 1000 = open.
actuators:
  - {name: little, joint: little_proximal_joint, max_speed: 2.0, max_force: 10.0}
  - {name: ring, joint: ring_proximal_joint, max_speed: 2.0, max_force: 10.0}
  - {name: middle, joint: middle_proximal_joint, max_speed: 2.0, max_force: 10.0}
  - {name: index, joint: index_proximal_joint, max_speed: 2.0, max_force: 10.0}
  - {name: thumb_bend, joint: thumb_pitch_joint, max_speed: 0.8, max_force: 10.0}
  - {name: thumb_rotate, joint: thumb_yaw_joint, max_speed: 1.7, max_force: 10.0}

fingers:
  - name: thumb
    links: [thumb_base, thumb_proximal, thumb_intermediate, thumb_distal]
    contacts:
      - {link: thumb_distal, point: [0, 0, 0.0161], pad: 0.0085}
      - {link: thumb_distal, point: [0, 0, 0.006], pad: 0.0085}
      - {link: thumb_intermediate, point: [0, 0, 0.011], pad: 0.0085}
      - {link: thumb_proximal, point: [0, 0, 0.040], pad: 0.009}
  - name: index
    links: [index_proximal, index_intermediate]
    contacts:
      - {link: index_intermediate, point: [0, 0, 0.0375], pad: 0.0075}
      - {link: index_intermediate, point: [0, 0, 0.0270], pad: 0.0075}
      - {link: index_intermediate, point: [0, 0, 0.0067], pad: 0.0075}
      - {link: index_proximal, point: [0, 0, 0.016], pad: 0.0075}
  - name: middle
    links: [middle_proximal, middle_intermediate]
    contacts:
      - {link: middle_intermediate, point: [0, 0, 0.0405], pad: 0.0075}
      - {link: middle_intermediate, point: [0, 0, 0.0288], pad: 0.0075}
      - {link: middle_intermediate, point: [0, 0, 0.0072], pad: 0.0075}
      - {link: middle_proximal, point: [0, 0, 0.016], pad: 0.0075}
  - name: ring
    links: [ring_proximal, ring_intermediate]
    contacts:
      - {link: ring_intermediate, point: [0, 0, 0.0375], pad: 0.0075}
      - {link: ring_intermediate, point: [0, 0, 0.0270], pad: 0.0075}
      - {link: ring_intermediate, point: [0, 0, 0.0067], pad: 0.0075}
      - {link: ring_proximal, point: [0, 0, 0.016], pad: 0.0075}
  - name: little
    links: [little_proximal, little_intermediate]
    contacts:
      - {link: little_intermediate, point: [0, 0, 0.0295], pad: 0.0075}
      - {link: little_intermediate, point: [0, 0, 0.0222], pad: 0.0075}
      - {link: little_intermediate, point: [0, 0, 0.0055], pad: 0.0075}
      - {link: little_proximal, point: [0, 0, 0.016], pad: 0.0075}

# 16 types, precision -> power: wrap level major (tip, pad, mid, wrap), finger set minor.
grasp_types:
  - {name: pinch_tip, fingers: [thumb, index], wrap: 0, thumb_rotation: 1.308, approach_angle: 0.3}
  - {name: tripod_tip, fingers: [thumb, index, middle], wrap: 0, thumb_rotation: 1.2, approach_angle: 0.3}
  - {name: thumb3_tip, fingers: [thumb, index, middle, ring], wrap: 0, thumb_rotation: 1.1, approach_angle: 0.3}
  - {name: thumb4_tip, fingers: [thumb, index, middle, ring, little], wrap: 0, thumb_rotation: 1.0, approach_angle: 0.3}
  - {name: pinch_pad, fingers: [thumb, index], wrap: 1, thumb_rotation: 1.308, approach_angle: 0.5}
  - {name: tripod_pad, fingers: [thumb, index, middle], wrap: 1, thumb_rotation: 1.2, approach_angle: 0.5}
  - {name: thumb3_pad, fingers: [thumb, index, middle, ring], wrap: 1, thumb_rotation: 1.1, approach_angle: 0.5}
  - {name: thumb4_pad, fingers: [thumb, index, middle, ring, little], wrap: 1, thumb_rotation: 1.0, approach_angle: 0.5}
  - {name: pinch_mid, fingers: [thumb, index], wrap: 2, thumb_rotation: 1.308, approach_angle: 0.8}
  - {name: tripod_mid, fingers: [thumb, index, middle], wrap: 2, thumb_rotation: 1.2, approach_angle: 0.8}
  - {name: thumb3_mid, fingers: [thumb, index, middle, ring], wrap: 2, thumb_rotation: 1.1, approach_angle: 0.8}
  - {name: thumb4_mid, fingers: [thumb, index, middle, ring, little], wrap: 2, thumb_rotation: 1.0, approach_angle: 0.8}
  - {name: pinch_wrap, fingers: [thumb, index], wrap: 3, thumb_rotation: 1.308, approach_angle: 1.2}
  - {name: tripod_wrap, fingers: [thumb, index, middle], wrap: 3, thumb_rotation: 1.2, approach_angle: 1.2}
  - {name: thumb3_wrap, fingers: [thumb, index, middle, ring], wrap: 3, thumb_rotation: 1.1, approach_angle: 1.2}
  - {name: thumb4_wrap, fingers: [thumb, index, middle, ring, little], wrap: 3, thumb_rotation: 1.0, approach_angle: 1.2}
