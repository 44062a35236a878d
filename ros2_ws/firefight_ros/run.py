"""Start one node in its own process, spin it, and shut it down cleanly (Ctrl-C, SIGTERM or, for
the simulator, the end of its episode)."""

from __future__ import annotations

import ctypes
import os
import signal
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from firefight_ros.params import ParameterError


def die_with_parent() -> None:
    """Started by a launcher (FIREFIGHT_PARENT_PID set): take SIGTERM when it dies, so that a killed
    launcher leaves no orphan (Linux prctl PR_SET_PDEATHSIG; elsewhere nothing)."""
    parent = os.environ.get("FIREFIGHT_PARENT_PID")
    if not parent or not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(1, signal.SIGTERM, 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    if os.getppid() != int(parent):           # it died before the line above
        sys.exit(0)


def run_node(node_class, args=None) -> int:
    die_with_parent()
    rclpy.init(args=args)
    try:
        try:
            node = node_class()
        except ParameterError as e:
            print(f"[FATAL] {node_class.__name__}: {e}", file=sys.stderr, flush=True)
            return 2
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            done = getattr(node, "finished", None)
            if done is not None:
                executor.spin_until_future_complete(done)
            else:
                executor.spin()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            executor.remove_node(node)
            node.destroy_node()
        return node.exit_code() if hasattr(node, "exit_code") else 0
    finally:
        if rclpy.ok():
            rclpy.shutdown()


def main_for(node_class):
    """`main()` for a node module: `ros2 run firefight uav_node` and `python -m uav_node.node`."""
    def main(args=None):
        sys.exit(run_node(node_class, args))
    return main
