"""Test helper process: a std_srvs/SetBool server (/setbool_server/set) that answers with the
request it got, so a test can see what a client filled in."""
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from std_srvs.srv import SetBool


def main() -> None:
    rclpy.init(args=sys.argv)
    node = rclpy.create_node("setbool_server")

    def answer(request, response):
        response.success, response.message = True, f"data={request.data}"
        return response

    node.create_service(SetBool, "~/set", answer)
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
