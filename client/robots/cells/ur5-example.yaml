# Example: a UR5 (CB3, ur_rtde) with an Inspire RH56 on RS-485 and a D415 on a stand looking
# down at the table (the paper's static cell). Replace the addresses, then run
# `multigrasp cell calibrate` to fill transforms.camera_to_base. Base frame = the UR
# controller's "base" (the pendant's Base feature), m and rad.
name: ur5-example
description: UR5 + Inspire RH56DFX (RS-485) + RealSense D415 on a stand
arm:
  kind: ur5
  address: 192.168.1.10
  workspace: {min: [-0.75, -0.75, -0.02], max: [0.0, 0.2, 0.6]}
  speed: 0.25
  acceleration: 0.8
  approach_speed: 0.05
  lift_speed: 0.1
  speed_scale: 0.5
  payload: {mass: 0.65, cog: [0.0, 0.0, 0.07]}
  home: {xyz: [-0.35, -0.45, 0.35], rpy: [3.14159265, 0.0, 0.0]}
  drop: {xyz: [-0.1, -0.55, 0.25], rpy: [3.14159265, 0.0, 0.0]}
  servo: {time: 0.008, lookahead: 0.1, gain: 300}
hand:
  kind: inspire
  transport: serial
  address: /dev/ttyUSB0
  baudrate: 115200
  hand_id: 1
  force_limit: 500
  close_speed: 1000
camera:
  kind: realsense
  serial: "000000000000"
  stream: [640, 480, 30]
  mount: stand
transforms:
  camera_to_base: {xyz: [-0.4, -0.45, 0.65], rpy: [3.14159265, 0.0, 0.0]}  # placeholder: calibrate
  flange_to_hand: {xyz: [0.0, 0.0, 0.012], rpy: [0.0, 0.0, -1.57079633]}   # 12 mm adapter plate
safety:
  table_z: -0.01
  clearance: 0.005
  step_timeout: 15.0
  close_timeout: 3.0
  lift_height: 0.15
  confirm: true
