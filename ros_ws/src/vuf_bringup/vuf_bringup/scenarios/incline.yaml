# Paper Section 5.2: an incline that comes toward the tool at 1.8/350 m/s while the tool moves
# along +y at 0.02 m/s (slope -0.25714), so constant impedance with d = 350 settles at 6.8 N.
name: incline
description: "Kong & Huang Sec. 5.2: incline, x_e' = -1.8/350 m/s, k_e = 320 N/m, f_r = 5 N"
duration: 25.0
dt: 0.002
environment:
  surface: incline
  x_e: 0.4
  k_e: 320.0
  c_e: 0.0
  slope: -0.25714
sensor: {noise_std: 0.0, bias: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], cutoff_hz: 0.0, seed: 0}
task:
  f_r: 5.0
  speed: 0.02
controller:
  strategy: vuf_mraic
  m: 2.0
  d: 40.0
  k: 0.0
