# The simulated cell with its camera on the wrist (multigrasp.sim.cell): the sim cell's UR5-like
# wrist and Inspire hand, the D415-like camera riding 8 cm beside the flange and looking along
# the flange axis. The arm's home pose is the observation pose: from it the camera looks
# straight down on the table centre from 0.62 m, as high as the stand camera of `sim`. A camera
# that moves can look again where the image border cuts an object
# (`cell run --plate-policy look-again`). The simulated camera does not see the hand; on a real
# cell mount it so that the fingers stay out of the view, or crop them with a workspace.
# Poses in the arm's base frame (m, rad); table top z = 0.
name: sim-wrist
description: simulated UR5 + Inspire RH56 + wrist-mounted D415 (MuJoCo)
arm:
  kind: sim
  model: ur5
  workspace: {min: [0.0, -0.75, -0.05], max: [0.95, 0.6, 0.8]}
  speed: 0.5
  acceleration: 1.5
  approach_speed: 0.25
  lift_speed: 0.4
  speed_scale: 1.0
  payload: {mass: 0.6, cog: [0.0, 0.0, 0.06]}
  home: {xyz: [0.5, 0.08, 0.62], rpy: [3.14159265, 0.0, 0.0]}
  drop: {xyz: [0.25, -0.6, 0.3], rpy: [3.14159265, 0.0, 0.0]}
hand:
  kind: sim
  transport: sim
  profile: inspire
  force_limit: 1000
camera:
  kind: sim
  mount: wrist
  stream: [424, 240, 30]
transforms:
  # 8 cm along the flange's x axis, looking along its z axis (down at the home pose)
  camera_to_flange: {xyz: [0.08, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
  # the hand's wrist frame turned a quarter turn about the flange axis (the adapter plate)
  flange_to_hand: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, -1.57079633]}
safety:
  table_z: 0.0
  clearance: 0.0
  step_timeout: 10.0
  close_timeout: 3.0
  lift_height: 0.2
  confirm: false
sim:
  base_in_world: {xyz: [0.0, -0.5, 0.0], rpy: [0.0, 0.0, 1.57079633]}
  reach: 0.85
  max_speed: 1.0
