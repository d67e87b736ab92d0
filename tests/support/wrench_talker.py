"""Test helper process: publishes WrenchStamped with known values (force.x = 0.5 * i) until stopped."""
import sys

import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from vuf_msgs_py.qos import qos_for
from vuf_msgs_py.topics import WRENCH


def main() -> None:
    rclpy.init(args=sys.argv)
    node = rclpy.create_node("wrench_talker")
    pub = node.create_publisher(WrenchStamped, WRENCH, qos_for(WRENCH))
    count = [0]

    def publish() -> None:
        msg = WrenchStamped()
        i = count[0]
        msg.header.stamp.sec, msg.header.stamp.nanosec = i, 1000 * i
        msg.header.frame_id = "base_link"
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = 0.5 * i, -1.25, 1e-3 * i
        msg.wrench.torque.z = 3.0
        pub.publish(msg)
        count[0] += 1

    node.create_timer(0.01, publish)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
