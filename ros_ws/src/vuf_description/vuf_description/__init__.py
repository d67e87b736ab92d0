"""vuf_description: the arms we ship, in one place that the simulator and the controller both read.

Why a package and not the URDF alone: the URDF is what crosses the graph (arm_sim publishes it
on /robot_description, ik_pid builds its Pinocchio model from it and never from these modules,
so a user's own arm or real driver needs nothing of ours), but an arm also has facts a URDF
does not carry: its source and the choices we made (inertias, friction), and the start pose of
the task. Those live here as numbers (numpy only, no rclpy, no Pinocchio) that `vuf_arm_sim`
(plant, URDF generation) and `vuf_bringup` (start pose, limits for the metrics) import;
`vuf_controller` imports only the task geometry (`model.TOOL_ROTATION`, start offsets), which
belongs to the task, not to an arm. `rbd` holds the compiled rigid-body kernels (numba through
vuf_msgs_py.jit) both packages step with; `rbd_model.chain_from_model` reads their arrays from a
Pinocchio model the caller built (Pinocchio is never imported here).

    from vuf_description import arm, urdf_text
    arm("ur5e").effort_limits, urdf_text("ur5e")
"""
from .arms import ARM_NAMES, ARMS, DEFAULT_ARM, DEFAULT_ARM_NAME, arm
from .urdf import generate_urdf, urdf_text

__all__ = ["ARM_NAMES", "ARMS", "DEFAULT_ARM", "DEFAULT_ARM_NAME", "arm", "generate_urdf", "urdf_text"]
