"""Test helper process for the `vuf topic|node|param` verbs: node ``param_node``.

Parameters come from the `TalkerParams` dataclass through vuf_msgs_py.params.ParameterBinding
(group ``talker``: typed, ranged, one read only). Every 1/rate_hz s it publishes, for tick i:
WrenchStamped on /ft_sensor/wrench (stamp = (i, 1000 i) ns, force = (0.5 i, -1.25, 1e-3 i),
torque.z = the current ``talker.gain``), JointState on /joint_states (joints j1..j6, position
k = 0.1 k + 1e-3 i, velocity = ``talker.weights`` padded, no effort) and /clock (best effort);
once at start a transient-local /robot_description. Exits 0 on SIGINT.
"""
import dataclasses
from dataclasses import field

from vuf_msgs_py.runtime import run_node

JOINTS = tuple(f"j{k}" for k in range(1, 7))
DESCRIPTION = "<robot name='param_node_arm'/>"


@dataclasses.dataclass(frozen=True)
class TalkerParams:
    rate_hz: float = field(default=50.0, metadata={
        "range": (1.0, 1000.0), "unit": "Hz", "read_only": True, "description": "publish rate"})
    gain: float = field(default=60.0, metadata={
        "range": (0.0, 100.0), "unit": "N/m", "description": "published as wrench.torque.z"})
    count: int = field(default=3, metadata={"range": (0, 10), "description": "a ranged integer"})
    label: str = field(default="plane", metadata={
        "choices": ("plane", "incline", "sine"), "description": "a string with choices"})
    weights: tuple = field(default=(1.0, 2.0, 3.0), metadata={
        "range": (0.0, 10.0), "description": "published as the first joint velocities"})
    enabled: bool = field(default=True, metadata={"description": "publish at all"})


def make_node():
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from vuf_msgs_py.params import ParameterBinding
    from vuf_msgs_py.qos import qos_for
    from vuf_msgs_py.topics import CLOCK_TOPIC, JOINT_STATES, ROBOT_DESCRIPTION, WRENCH

    node = rclpy.create_node("param_node")
    binding = ParameterBinding(node, [("talker", TalkerParams())])
    wrench_pub = node.create_publisher(WrenchStamped, WRENCH, qos_for(WRENCH))
    joints_pub = node.create_publisher(JointState, JOINT_STATES, qos_for(JOINT_STATES))
    clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, qos_for(CLOCK_TOPIC))
    description_pub = node.create_publisher(String, ROBOT_DESCRIPTION, qos_for(ROBOT_DESCRIPTION))
    description_pub.publish(String(data=DESCRIPTION))
    tick = [0]

    def publish() -> None:
        params = binding["talker"]
        if not params.enabled:
            return
        i = tick[0]
        tick[0] += 1
        wrench = WrenchStamped()
        wrench.header.stamp.sec, wrench.header.stamp.nanosec = i, 1000 * i
        wrench.header.frame_id = "base_link"
        wrench.wrench.force.x, wrench.wrench.force.y, wrench.wrench.force.z = 0.5 * i, -1.25, 1e-3 * i
        wrench.wrench.torque.z = params.gain
        wrench_pub.publish(wrench)
        joints = JointState()
        joints.header = wrench.header
        joints.name = list(JOINTS)
        joints.position = [0.1 * k + 1e-3 * i for k in range(1, 7)]
        joints.velocity = (list(params.weights) + [0.0] * 6)[:6]
        joints_pub.publish(joints)
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = i, 1000 * i
        clock_pub.publish(clock)

    node.create_timer(1.0 / binding["talker"].rate_hz, publish)
    return node


if __name__ == "__main__":
    raise SystemExit(run_node(make_node))
