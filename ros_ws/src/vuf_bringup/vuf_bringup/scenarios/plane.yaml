# Paper Section 5.1: a plane at x_e = 0.4 m, unknown stiffness; constant impedance d = 40 suffices.
name: plane
description: "Kong & Huang Sec. 5.1: plane x_e = 0.4 m, k_e = 320 N/m, f_r = 5 N"
duration: 25.0
dt: 0.002
environment:
  surface: plane
  x_e: 0.4
  k_e: 320.0
  c_e: 0.0
sensor: {noise_std: 0.0, bias: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], cutoff_hz: 0.0, seed: 0}
task:
  f_r: 5.0
  speed: 0.02
controller:
  strategy: constant
  m: 2.0
  d: 40.0
  k: 0.0
