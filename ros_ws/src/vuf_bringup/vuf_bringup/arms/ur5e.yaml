# Per-arm scenario defaults of plant.arm = ur5e: what a scenario does not set itself.
# Joint PID (vuf_controller/pid.py's rule, as for the Table 2 arm's defaults): joints 1-5
# kp = J*OMEGA^2, kd = 2*ZETA*J*OMEGA, ki = kp*OMEGA/16 with OMEGA = 60 rad/s, ZETA = 0.7 and J the
# geometric mean of the largest M_ii(q) and the largest 1/(M(q)^-1)_ii over the task path of the
# UR5e URDF: 0.96, 1.20, 0.66, 0.019, 0.0051 kg*m^2 (tests/vuf_bringup/test_arm_defaults.py
# recomputes them). Joint 6: pid.J6_GAINS (friction-dominated, same friction model).
# The Table 2 arm's gains (pid.py's defaults) would make the light UR5e wrist unstable
# (joint 5: kd*dt/J = 5 > 2).
pid:
  kp: [3456.0, 4320.0, 2376.0, 68.4, 18.36, 40.0]
  ki: [12960.0, 16200.0, 8910.0, 256.5, 68.85, 200.0]
  kd: [80.64, 100.8, 55.44, 1.596, 0.4284, 0.2]
  effort_limit: [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
  integral_limit: [30.0, 30.0, 30.0, 5.6, 5.6, 5.6]
