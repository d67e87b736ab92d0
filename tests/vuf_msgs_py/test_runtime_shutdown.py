"""A node stopped while a callback publishes: rclpy's signal handler invalidates the context from
its own thread, so the callback's publish raises rclpy's RCLError. run_node must end that node as
the stop it is (exit 0, no traceback), and still fail a node whose publish fails while the
context is fine."""
import os
import subprocess
import sys
import textwrap

NODE = textwrap.dedent("""
    import sys
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import String
    from vuf_msgs_py.runtime import run_node

    SHUT_DOWN_FIRST = sys.argv[1] == "stopped"

    class LatePublisher(Node):
        def __init__(self):
            super().__init__("late_publisher")
            self.pub = self.create_publisher(String, "/late", 1)
            self.create_timer(0.01, self.tick)

        def tick(self):
            if SHUT_DOWN_FIRST:
                rclpy.try_shutdown()  # what the SIGINT handler does while this callback runs
                self.pub.publish(String(data="late"))
            else:
                self.pub.destroy()  # a broken publisher on a live context: a real failure
                self.pub.publish(String(data="broken"))

    sys.exit(run_node(LatePublisher, ["late_publisher"]))
""")


def _run(case: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", NODE, case], capture_output=True, text=True, timeout=120,
                          env=dict(os.environ))


def test_a_publish_into_a_stopped_context_ends_the_node_cleanly(ros_domain):
    done = _run("stopped")
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr, done.stderr


def test_a_publish_that_fails_on_a_live_context_still_fails_the_node(ros_domain):
    done = _run("live")
    assert done.returncode != 0, done.stderr
    assert "Traceback" in done.stderr


COMPOSED = textwrap.dedent("""
    import sys
    from rclpy.node import Node
    from vuf_msgs_py.runtime import run_nodes

    class Failing(Node):  # ends itself with an exit code, as ik_pid does on a bad robot description
        def __init__(self):
            super().__init__("failing")
            self.finished, self.exit_code = False, 0
            self.create_timer(0.05, self.fail)

        def fail(self):
            self.finished, self.exit_code = True, 3

    class Running(Node):  # never finishes on its own, as the controller
        def __init__(self):
            super().__init__("running")

    sys.exit(run_nodes([Running, Failing], ["composed"]))
""")


def test_a_composed_node_that_fails_ends_its_process_with_its_code(ros_domain):
    """In one process a node that fails must end the process, as its own process would have
    exited: the others would otherwise spin on and the failure show only as a stall."""
    done = subprocess.run([sys.executable, "-c", COMPOSED], capture_output=True, text=True, timeout=60,
                          env=dict(os.environ))
    assert done.returncode == 3, done.stderr
