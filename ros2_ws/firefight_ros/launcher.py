"""Run one episode on the firefight ROS 2 graph and print its metrics.

    python ros2_ws/launch.py --suite static --seed 0 [--policy DIR] [--composed] [--json out.json] [--trace FILE]
    firefight launch ...                                     (the same)

Starts 1 simulator + 1 command centre + M base + N UAV nodes, one process each (or all in one
process with --composed), on a ROS domain of its own with localhost-only discovery unless told
otherwise (--domain-id, --discovery-range); waits until every node has matched, shows the
episode's progress, prints the final metrics (those of `firefight sim`, then the transport's
figures), and stops every node on completion or Ctrl-C, leaving no process behind. Without
--policy the graph runs the scripted hierarchy. Node parameters: ros2_ws/params.yaml (standard
ROS 2 params file); the run's copy is handed to every node with --ros-args --params-file.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path

from firefight_ros.graph import DISCOVERY_RANGES, Graph, GraphConfig, GraphError
from sim_node.lockstep import MODES
from sim_node.scenario import SUITES, ScenarioError


def _print_block(title: str, values: dict) -> None:
    print(title)
    width = max(len(k) for k in values)
    for k, v in values.items():
        if isinstance(v, float):
            v = f"{v:.4g}"
        print(f"  {k:<{width}}  {v}")


class Progress:
    """The episode's step from /clock (sim time, 10 s a step), on a monitor node of its own."""

    def __init__(self, graph: Graph, show: bool):
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        self.rclpy = rclpy
        self.context = rclpy.Context()
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = graph.cfg.discovery_range  # read when the context starts
        rclpy.init(context=self.context, domain_id=graph.domain_id)
        self.node = rclpy.create_node("launcher", namespace="/firefight", context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.node.create_subscription(Clock, "/clock", self.on_clock,
                                      QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.dt = graph.scenario.time.dt_s
        self.limit = graph.scenario.step_limit
        self.step = None
        self.first_clock = None
        self.bar = None
        self.show = show

    def on_clock(self, msg) -> None:
        step = int(round((msg.clock.sec + msg.clock.nanosec * 1e-9) / self.dt))
        if self.first_clock is None:
            self.first_clock = time.monotonic()
            if self.show:
                from tqdm import tqdm
                self.bar = tqdm(total=self.limit, unit="step", desc="episode", file=sys.stderr, leave=False)
        if self.bar is not None and step > (self.step or 0):
            self.bar.update(step - (self.step or 0))
        self.step = step

    def tick(self) -> None:
        self.executor.spin_once(timeout_sec=0.1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="ros2_ws/launch.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--suite", choices=SUITES, default="static")
    p.add_argument("--scenario", metavar="FILE", help="a scenario YAML (may `extends:` a suite) instead of --suite")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--policy", default="scripted", metavar="DIR",
                   help="a policy folder (training/export.py), or scripted (default) or random")
    p.add_argument("--sample", action="store_true", help="with a policy folder: sample instead of argmax")
    p.add_argument("--composed", action="store_true", help="every node in one process")
    p.add_argument("--mode", choices=MODES, default="lockstep")
    p.add_argument("--lockstep-timeout", type=float, default=5.0, metavar="S",
                   help="wall seconds before a step advances without a missing command (default 5)")
    p.add_argument("--realtime-factor", type=float, default=1.0, metavar="X", help="--mode realtime: sim s per wall s")
    p.add_argument("--json", metavar="FILE", help="write the metrics and the transport's figures as JSON")
    p.add_argument("--trace", metavar="FILE", help="write the episode's trace (as `firefight sim --trace`)")
    p.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else one of its own)")
    p.add_argument("--discovery-range", choices=DISCOVERY_RANGES, default="LOCALHOST",
                   help="ROS_AUTOMATIC_DISCOVERY_RANGE for every node (default LOCALHOST)")
    p.add_argument("--log-level", default="info", choices=("debug", "info", "warn", "error"),
                   help="the nodes' log level (debug: what each decided and why)")
    p.add_argument("--use-sim-time", action="store_true", help="the agent nodes run on /clock (logs in sim time)")
    p.add_argument("--run-dir", metavar="DIR", help="keep the params file, logs and result here")
    p.add_argument("--timeout", type=float, default=None, metavar="S", help="give up after S wall seconds")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--inject", metavar="FILE", help="fires and failures to inject at their steps (as firefight sim --inject)")
    args = p.parse_args(argv)
    try:
        graph = Graph(GraphConfig(suite=args.suite, scenario_file=args.scenario, seed=args.seed, policy=args.policy,
                                  sample=args.sample, composed=args.composed, mode=args.mode,
                                  lockstep_timeout_s=args.lockstep_timeout, realtime_factor=args.realtime_factor,
                                  trace_file=args.trace, inject_file=args.inject, domain_id=args.domain_id,
                                  discovery_range=args.discovery_range, log_level=args.log_level,
                                  use_sim_time=True if args.use_sim_time else None, run_dir=args.run_dir))
    except (GraphError, ScenarioError) as e:
        print(f"launch.py: {e}", file=sys.stderr)
        return 2
    if args.policy not in ("scripted", "random"):  # refuse a folder for another spec before any node starts
        from firefight.levels.config import load_levels
        from firefight.policies import PolicyFolderError, load_policy_folder
        try:
            load_policy_folder(args.policy, load_levels(), graph.scenario.name)
        except PolicyFolderError as e:
            print(f"launch.py: --policy {e}", file=sys.stderr)
            return 2
    interrupted = []
    signal.signal(signal.SIGINT, lambda *_: interrupted.append(True))
    signal.signal(signal.SIGTERM, lambda *_: interrupted.append(True))
    where = "one process" if args.composed else f"{len(graph.processes())} processes"
    print(f"launch.py: {len(graph.names)} nodes in {where}, ROS_DOMAIN_ID={graph.domain_id} "
          f"({args.discovery_range}); logs in {graph.run_dir / 'logs'}", file=sys.stderr)
    t0 = time.monotonic()
    graph.start()
    progress = Progress(graph, show=not args.quiet and sys.stderr.isatty())
    status = 0
    try:
        def tick():
            if interrupted:
                raise KeyboardInterrupt
            progress.tick()
        result = graph.wait(args.timeout, on_tick=tick)
    except KeyboardInterrupt:
        print("launch.py: interrupted; stopping every node", file=sys.stderr)
        status = 130
    except GraphError as e:
        print(f"launch.py: {e}", file=sys.stderr)
        status = 1
    finally:
        progress.close()
        graph.stop()
    left = graph.alive()
    if left:
        print(f"launch.py: still running after stop: {', '.join(left)}", file=sys.stderr)
        status = status or 1
    if status:
        return status
    wall = time.monotonic() - t0
    m, g = result["metrics"], result["graph"]
    print(f"launch.py: suite {m['suite']}, seed {m['seed']}, method {m['method']} on the ROS 2 graph "
          f"({where}), {m['steps']} steps in {wall:.1f} s (start-up {g['startup_s']:.1f} s)")
    _print_block("metrics", m)
    _print_block("graph", {k: v for k, v in g.items() if k not in ("timeouts", "rss_mb")})
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.json}")
    graph.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
