"""Helpers for the tests that run the real ROS 2 graph: separate processes over Fast DDS on a domain
of the test's own, localhost discovery only."""

from __future__ import annotations

import os
import subprocess
import sys
import time
import zlib
from pathlib import Path

from firefight_ros.graph import Graph, GraphConfig, lease_domain_id

REPO = Path(__file__).resolve().parents[1]
# Long enough that a loaded CI machine never trips it in an equivalence run (a tick takes ~10-50 ms)
EQUIVALENCE_TIMEOUT_S = 60.0


def lease_domain_for(nodeid: str):
    """A domain of 1..100 that no other test or process on this machine holds while the returned
    file is open (firefight_ros/graph.py::lease_domain_id: an flock, so two concurrent pytest
    processes cannot pick the same one); the search starts from a hash of the test and the pid.
    (id, lease); tests take it from the `domain_id` fixture (tests/conftest.py), held for the test."""
    return lease_domain_id(1 + (zlib.crc32(nodeid.encode()) + os.getpid()) % 100)


def env_for(domain_id: int) -> dict:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    env.setdefault("NUMBA_CACHE_DIR", str(REPO / ".numba_cache"))
    return env


def processes_with(text: str) -> list[int]:
    """Live processes whose command line contains `text` (a run's params-file path)."""
    out = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            cmdline = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = next((ln for ln in (proc / "status").read_text().splitlines() if ln.startswith("State:")), "")
        except OSError:
            continue
        if text in cmdline and "zombie" not in state:
            out.append(int(proc.name))
    return out


def run_graph(cfg: GraphConfig, timeout_s: float = 300.0, during=None) -> tuple[dict, Graph]:
    """Run one episode on the graph; `during(graph)` runs once the episode is over but before the
    agent nodes stop. Every process is gone afterwards (asserted)."""
    graph = Graph(cfg)
    graph.start()
    try:
        result = graph.wait(timeout_s)
        if during is not None:
            during(graph)
    finally:
        graph.stop()
    assert graph.alive() == []
    assert processes_with(str(graph.params_file)) == []
    return result, graph


def start_stock_subscriber(domain_id: int, topics: list[str], out: Path) -> subprocess.Popen:
    """A plain std_msgs/String subscriber at default QoS in a separate process, as `ros2 topic echo`
    subscribes when told nothing: it writes `topic<TAB>data` lines to `out`; 'ready' on stdout
    once its subscriptions exist."""
    code = f"""
import sys, rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("stock_echo")
out = open({str(out)!r}, "w")
for t in {topics!r}:
    node.create_subscription(String, t, lambda m, t=t: (out.write(t + "\\t" + m.data + "\\n"), out.flush()), 10)
print("ready", flush=True)
try:
    rclpy.spin(node)
except BaseException:
    pass
"""
    proc = subprocess.Popen([sys.executable, "-c", code], env=env_for(domain_id), stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    return proc


def wait_for(predicate, timeout_s: float, what: str):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


class SpunNode:
    """A test's own rclpy participant on the graph's domain, spun on a thread of its own.
    Subclasses create their subscriptions or clients on `self.node`, then call `_spin_start`."""

    def __init__(self, domain_id: int, name: str, **node_options):
        import rclpy
        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(args=[], context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context, **node_options)

    def _spin_start(self):
        import threading

        from rclpy.executors import SingleThreadedExecutor
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except Exception:
            pass

    def close(self):
        self.rclpy.shutdown(context=self.context)
        self.thread.join(5)


class Watcher(SpunNode):
    """The test's own view of a running graph, from a separate participant: the current step (from
    /clock) and the latest message of some topics (std_msgs/String JSON)."""

    def __init__(self, domain_id: int, topics: list[str] = ()):
        import json

        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import String
        super().__init__(domain_id, "test_watcher")
        self.step = -1
        self.latest: dict[str, dict] = {}
        self.node.create_subscription(Clock, "/clock", lambda m: setattr(self, "step", m.clock.sec // 10),
                                      QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        for t in topics:
            self.node.create_subscription(String, t, lambda m, t=t: self.latest.__setitem__(t, json.loads(m.data)), 10)
        self._spin_start()
