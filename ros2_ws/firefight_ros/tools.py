"""`firefight echo` and `firefight topics`: thin rclpy tools for watching a running graph (there is
no `ros2` command on PyPI; on a full ROS install `ros2 topic echo` and `ros2 topic list -v` do the
same).

    firefight echo /firefight/cca/assignment [--once] [--field hotspot_id,base]
    firefight topics [--json]

Both join the domain of $ROS_DOMAIN_ID (or --domain-id) with localhost-only discovery unless
$ROS_AUTOMATIC_DISCOVERY_RANGE says otherwise. `echo` subscribes with the topic's own QoS
(firefight_msgs_json/topics.py), so a latched topic shows its last message at once, and prints
each message as indented JSON (`---` between messages, as `ros2 topic echo`).
"""

from __future__ import annotations

import json
import os
import re
import sys
import time

TOPIC_PATTERNS = [  # the topic map's names, for any number of bases and UAVs
    (r"/firefight/layout", "LAYOUT_QOS"), (r"/firefight/world_state", "WORLD_QOS"),
    (r"/firefight/events", "EVENT_QOS"), (r"/firefight/cca/assignment", "ASSIGNMENT_QOS"),
    (r"/firefight/ba_\d+/summary", "SUMMARY_QOS"), (r"/firefight/uav_\d+/task", "TASK_QOS"),
    (r"/firefight/uav_\d+/command", "COMMAND_QOS"), (r"/firefight/uav_\d+/status", "STATUS_QOS"),
    (r"/clock", "CLOCK_QOS"),
]


def topic_qos(topic: str):
    from firefight_msgs_json import topics
    for pattern, name in TOPIC_PATTERNS:
        if re.fullmatch(pattern, topic):
            return getattr(topics, name)
    return None


def _context(domain_id):
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    context = rclpy.Context()
    kwargs = {"domain_id": domain_id} if domain_id is not None else {}
    rclpy.init(args=[], context=context, **kwargs)
    return rclpy, context


def pick(data, fields: list[str]):
    """The named fields of a decoded message (a dotted path: `uav_x.3`); the whole of it if none."""
    if not fields:
        return data
    out = {}
    for f in fields:
        value = data
        for part in f.split("."):
            try:
                value = value[int(part)] if isinstance(value, list) else value[part]
            except (KeyError, IndexError, ValueError, TypeError):
                raise SystemExit(f"firefight echo: field {f!r} is not in the message (fields: {', '.join(data)})")
        out[f] = value
    return out if len(fields) > 1 else out[fields[0]]


def echo(topic: str, once: bool = False, fields=(), domain_id=None, timeout_s: float | None = None,
         out=None) -> int:
    qos = topic_qos(topic)
    if qos is None:
        print(f"firefight echo: {topic} is not a topic of the firefight graph (see `firefight topics`)", file=sys.stderr)
        return 2
    rclpy, context = _context(domain_id)
    from firefight_ros.qos import profile
    node = rclpy.create_node("firefight_echo", context=context, start_parameter_services=False)
    seen = []

    if topic == "/clock":
        from rosgraph_msgs.msg import Clock

        def show(msg):
            seen.append(1)
            print(json.dumps({"clock_s": msg.clock.sec + msg.clock.nanosec * 1e-9}), file=out, flush=True)
        node.create_subscription(Clock, topic, show, profile(qos, reader=True))
    else:
        from std_msgs.msg import String

        def show(msg):
            try:
                data = json.loads(msg.data)
            except json.JSONDecodeError:
                print(f"firefight echo: not JSON: {msg.data[:200]!r}", file=sys.stderr)
                return
            seen.append(1)
            value = pick(data, list(fields))
            print(json.dumps(value, indent=2) + "\n---", file=out, flush=True)
        node.create_subscription(String, topic, show, profile(qos, reader=True))
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    end = None if timeout_s is None else time.monotonic() + timeout_s
    from rclpy.executors import ExternalShutdownException
    try:
        while not (once and seen) and (end is None or time.monotonic() < end):
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):  # Ctrl-C
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        if context.ok():
            rclpy.shutdown(context=context)
    if once and not seen:
        print(f"firefight echo: nothing on {topic} within {timeout_s:.0f} s", file=sys.stderr)
        return 1
    return 0


def topics(domain_id=None, wait_s: float = 3.0, as_json: bool = False, out=None) -> int:
    """Every topic of the graph with its type, publishers and subscribers (node names)."""
    rclpy, context = _context(domain_id)
    node = rclpy.create_node("firefight_topics", context=context, start_parameter_services=False)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    end = time.monotonic() + wait_s  # discovery takes a few seconds
    from rclpy.executors import ExternalShutdownException
    try:
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    rows = []
    for name, types in sorted(node.get_topic_names_and_types()):
        if name in ("/rosout", "/parameter_events"):
            continue

        def names(infos):
            return sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos
                          if i.node_name not in ("firefight_topics",))
        rows.append({"topic": name, "type": ",".join(types),
                     "publishers": names(node.get_publishers_info_by_topic(name)),
                     "subscribers": names(node.get_subscriptions_info_by_topic(name))})
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=context)
    if as_json:
        print(json.dumps(rows, indent=2), file=out)
        return 0
    if not rows:
        print("firefight topics: no topics (is a graph running on this ROS_DOMAIN_ID?)", file=sys.stderr)
        return 1
    for r in rows:
        print(f"{r['topic']} [{r['type']}]", file=out)
        print(f"  publishers:  {', '.join(r['publishers']) or '-'}", file=out)
        print(f"  subscribers: {', '.join(r['subscribers']) or '-'}", file=out)
    return 0


def inject(kind: str, fields: dict, domain_id=None, timeout_s: float = 20.0, out=None) -> int:
    """`firefight inject fire|failure|link|reset`: one request to the simulator node's service
    (firefight_ros/services.py); prints its reply. Exit status 0 accepted, 1 refused, 2 no reply."""
    from firefight_msgs_json.topics import SERVICES
    from firefight_ros.services import SetParameters, answer, make_request
    name = SERVICES[kind]
    rclpy, context = _context(domain_id)
    node = rclpy.create_node("firefight_inject", context=context, start_parameter_services=False)
    client = node.create_client(SetParameters, name)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        end = time.monotonic() + timeout_s
        while not client.service_is_ready() and time.monotonic() < end:  # discovery
            executor.spin_once(timeout_sec=0.1)
        if not client.service_is_ready():
            print(f"firefight inject: no service {name} within {timeout_s:.0f} s (is a graph running on this "
                  f"ROS_DOMAIN_ID?)", file=sys.stderr)
            return 2
        future = client.call_async(make_request(fields))
        executor.spin_until_future_complete(future, timeout_sec=max(0.1, end - time.monotonic()))
        if not future.done():
            print(f"firefight inject: {name} did not answer within {timeout_s:.0f} s", file=sys.stderr)
            return 2
        accepted, message = answer(future.result())
    finally:
        executor.shutdown()
        node.destroy_node()
        if context.ok():
            rclpy.shutdown(context=context)
    print(f"{'accepted' if accepted else 'refused'}: {message}", file=out)
    return 0 if accepted else 1
