# Paper Section 5.3: a sinusoidal surface (amplitude 10 mm, wavelength 0.2 m: a 10 s period at
# 0.02 m/s); VUF-MRAIC with d = 40, k = 40 as the paper selects.
name: sine
description: "Kong & Huang Sec. 5.3: sine surface A = 0.01 m, wavelength 0.2 m, f_r = 5 N"
duration: 25.0
dt: 0.002
environment:
  surface: sine
  x_e: 0.4
  k_e: 320.0
  c_e: 0.0
  amplitude: 0.01
  wavelength: 0.2
sensor: {noise_std: 0.0, bias: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], cutoff_hz: 0.0, seed: 0}
task:
  f_r: 5.0
  speed: 0.02
controller:
  strategy: vuf_mraic
  m: 2.0
  d: 40.0
  k: 40.0
