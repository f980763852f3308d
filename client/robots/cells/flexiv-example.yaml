# Example: a Flexiv Rizon 4 (flexivrdk 2.1, CPython 3.10/3.12) with an Inspire RH56 over Modbus
# TCP and a D435 on the wrist (eye-in-hand). Run `multigrasp cell calibrate` to fill
# transforms.camera_to_flange. Base frame = the Rizon's world frame, m and rad.
name: flexiv-example
description: Flexiv Rizon 4 + Inspire RH56 (Modbus TCP) + RealSense D435 on the wrist
arm:
  kind: flexiv
  address: Rizon4-000000
  workspace: {min: [0.25, -0.45, 0.0], max: [0.8, 0.45, 0.6]}
  speed: 0.25
  acceleration: 0.8
  approach_speed: 0.05
  lift_speed: 0.1
  speed_scale: 0.5
  payload: {mass: 0.7, cog: [0.0, 0.0, 0.08]}
  home: {xyz: [0.5, 0.0, 0.45], rpy: [3.14159265, 0.0, 0.0]}
  drop: {xyz: [0.4, 0.35, 0.3], rpy: [3.14159265, 0.0, 0.0]}
hand:
  kind: inspire
  transport: modbus
  address: 192.168.11.210
  port: 6000
  force_limit: 500
camera:
  kind: realsense
  serial: "000000000000"
  stream: [640, 480, 30]
  mount: wrist
transforms:
  camera_to_flange: {xyz: [0.07, 0.0, 0.03], rpy: [0.0, 0.0, 1.57079633]}  # placeholder: calibrate
  flange_to_hand: {xyz: [0.0, 0.0, 0.015], rpy: [0.0, 0.0, -1.57079633]}
safety:
  table_z: 0.0
  clearance: 0.005
  step_timeout: 15.0
  lift_height: 0.15
  confirm: true
