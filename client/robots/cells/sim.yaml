# The simulated cell (multigrasp.sim.cell): a UR5-like force-limited wrist, the Inspire hand
# and an overhead D415-like camera over the simulator's table (docs/design.md §11). The UR5's base stands
# at the table's -y edge, turned so its x axis points across the table; every pose below is in
# that base frame (m, rad). Table top: z = 0.
name: sim
description: simulated UR5 + Inspire RH56 + overhead D415 (MuJoCo)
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
  home: {xyz: [0.2, -0.25, 0.4], rpy: [3.14159265, 0.0, 0.0]}
  drop: {xyz: [0.25, -0.6, 0.3], rpy: [3.14159265, 0.0, 0.0]}
hand:
  kind: sim
  transport: sim
  profile: inspire
  force_limit: 1000
camera:
  kind: sim
  mount: stand
  stream: [424, 240, 30]
transforms:
  # from the world poses: camera at (0.05, -0.08, 0.62) looking at the table centre
  camera_to_base: {xyz: [0.42, -0.05, 0.62], quat: [-0.7032721, 0.70690786, -0.01677152, 0.07354146]}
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
