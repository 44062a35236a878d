"""What one received message costs an rclpy node here: a publisher process sends a 5 KB
std_msgs/String (a world state's size) at 200 Hz; this process subscribes and measures its own
CPU time per message taken, for the executor and node options the graph could use. Also whether
rclpy's experimental EventsExecutor idles quietly and stops on SIGINT.

    .venv/bin/python bench/bench_rclpy.py [--seconds 6] [--domain-id 97]

Localhost discovery only, on a domain of its own.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time

PUBLISHER = """
import time, rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("bench_publisher")
pub = node.create_publisher(String, "/bench", 32)
msg = String(data="x" * 5000)
end = time.time() + {seconds}
try:
    while time.time() < end and rclpy.ok():
        pub.publish(msg)
        time.sleep(0.005)
except BaseException:  # SIGINT: done
    pass
"""

EVENTS_IDLE = """
import rclpy
from rclpy.experimental import EventsExecutor
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("bench_idle")
node.create_subscription(String, "/nothing", lambda m: None, 10)
executor = EventsExecutor()
executor.add_node(node)
try:
    executor.spin()
except BaseException:
    pass
"""


def cpu_per_message(seconds: float, params: bool, raw: bool, events: bool) -> tuple[float, int]:
    import rclpy
    from std_msgs.msg import String
    context = rclpy.Context()
    rclpy.init(args=[], context=context)
    node = rclpy.create_node("bench_subscriber", context=context, start_parameter_services=params)
    count = [0]
    node.create_subscription(String, "/bench", lambda m: count.__setitem__(0, count[0] + 1), 32, raw=raw)
    if events:
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor(context=context)
    else:
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    publisher = subprocess.Popen([sys.executable, "-c", PUBLISHER.format(seconds=seconds + 4)])
    try:
        end = time.monotonic() + seconds + 3
        start = None
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
            if start is None and count[0] >= 50:  # matched and flowing
                start = (time.process_time(), count[0])
                end = time.monotonic() + seconds
        stop = (time.process_time(), count[0])
    finally:
        publisher.send_signal(signal.SIGINT)
        publisher.wait(10)
        node.destroy_node()
        rclpy.shutdown(context=context)
    if start is None:
        return float("nan"), 0
    n = stop[1] - start[1]
    return (stop[0] - start[0]) / max(1, n) * 1e6, n


def events_executor_idle(seconds: float) -> tuple[float, bool]:
    """Idle CPU share of an EventsExecutor node, and whether SIGINT stops it within 3 s."""
    proc = subprocess.Popen([sys.executable, "-c", EVENTS_IDLE])
    time.sleep(3.0)
    tick = os.sysconf("SC_CLK_TCK")

    def cpu():
        fields = open(f"/proc/{proc.pid}/stat").read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / tick
    c0 = cpu()
    time.sleep(seconds)
    share = (cpu() - c0) / seconds
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(3)
        stopped = True
    except subprocess.TimeoutExpired:
        stopped = False
        proc.kill()
        proc.wait(5)
    return share, stopped


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seconds", type=float, default=6.0)
    p.add_argument("--domain-id", type=int, default=97)
    args = p.parse_args(argv)
    os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    print(f"5 KB std_msgs/String at 200 Hz; load average {os.getloadavg()[0]:.1f}")
    for label, params, raw, events in (("SingleThreadedExecutor, parameter services (the nodes)", True, False, False),
                                       ("SingleThreadedExecutor, no parameter services", False, False, False),
                                       ("SingleThreadedExecutor, raw (serialised) messages", True, True, False),
                                       ("EventsExecutor (experimental)", True, False, True)):
        us, n = cpu_per_message(args.seconds, params, raw, events)
        print(f"  {label}: {us:.0f} us of CPU per message ({n} messages)", flush=True)
    share, stopped = events_executor_idle(args.seconds)
    print(f"  EventsExecutor idle: {share * 100:.0f} % of a core; stops on SIGINT: {stopped}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
