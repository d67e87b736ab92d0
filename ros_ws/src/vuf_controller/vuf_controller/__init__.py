"""Fuzzy engine, variable universe, MRAC, impedance strategies (constant, VUF-MRAIC, FTSMC), IK and joint PID, and the impedance_controller and ik_pid nodes."""
