"""Table 2 arm model (URDF generator), Pinocchio dynamics, contact environments, F/T sensor model and the arm_sim node."""
