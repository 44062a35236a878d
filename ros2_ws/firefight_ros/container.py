"""Every node of one graph in one process, on one SingleThreadedExecutor (`launch.py --composed`).

    python -m firefight_ros.container [--suite S | --scenario FILE] --ros-args --params-file FILE

The nodes are the same classes as in separate processes, named /firefight/sim, /firefight/cca,
/firefight/ba_<j> and /firefight/uav_<i>, each reading its parameters from the params file by that
name. The process ends when the simulator's episode does (its `exit_when_done`), or on Ctrl-C.
"""

from __future__ import annotations

import argparse
import importlib
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.utilities import remove_ros_args

from firefight_msgs_json.topics import NAMESPACE
from firefight_ros.params import ParameterError
from firefight_ros.run import die_with_parent
from sim_node.scenario import SUITES, load_scenario


# The node classes, loaded by name as a ROS component container loads its components: the glue
# below the nodes depends on none of them.
COMPONENTS = {"sim": "sim_node.node:SimNode", "cca": "command_center_node.node:CommandCentreNode",
              "ba": "base_node.node:BaseNode", "uav": "uav_node.node:UavNode"}


def component(kind: str):
    module, cls = COMPONENTS[kind].split(":")
    return getattr(importlib.import_module(module), cls)


def node_names(scenario) -> list[str]:
    return ["sim", "cca"] + [f"ba_{j}" for j in range(scenario.n_bases)] + [f"uav_{i}" for i in range(scenario.n_uavs)]


def main(argv=None) -> int:
    argv = sys.argv if argv is None else argv
    die_with_parent()
    p = argparse.ArgumentParser(prog="firefight_ros.container", description=__doc__)
    p.add_argument("--suite", choices=SUITES, default="static")
    p.add_argument("--scenario", metavar="FILE")
    args = p.parse_args(remove_ros_args(argv)[1:])
    scenario = load_scenario(path=args.scenario) if args.scenario else load_scenario(args.suite)
    SimNode, CommandCentreNode, BaseNode, UavNode = (component(k) for k in ("sim", "cca", "ba", "uav"))
    rclpy.init(args=argv)
    nodes = []
    try:
        try:
            sim = SimNode(node_name="sim", namespace=NAMESPACE)
            nodes = [sim, CommandCentreNode(node_name="cca", namespace=NAMESPACE)]
            nodes += [BaseNode(node_name=f"ba_{j}", namespace=NAMESPACE) for j in range(scenario.n_bases)]
            nodes += [UavNode(node_name=f"uav_{i}", namespace=NAMESPACE) for i in range(scenario.n_uavs)]
        except ParameterError as e:
            print(f"[FATAL] container: {e}", file=sys.stderr, flush=True)
            return 2
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        try:
            if sim.finished is not None:
                executor.spin_until_future_complete(sim.finished)
            else:
                executor.spin()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        return sim.exit_code()
    finally:
        for node in nodes:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
