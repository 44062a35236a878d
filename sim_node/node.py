"""The simulator node: owns FireFightSim (`SimulatorHost`, sim_node/host.py) on the ROS 2 graph and
steps it by the rule of sim_node/lockstep.py.

    ros2 run firefight sim_node --ros-args -p seed:=3 [-p mode:=realtime -p realtime_factor:=10.0]
    python -m sim_node.node --ros-args -r __node:=sim -r __ns:=/firefight --params-file ros2_ws/params.yaml

Publishes /clock (sim time: 10 s per step), /firefight/layout, /firefight/world_state every step
(and a last one with `done`) and /firefight/events; for people watching, /firefight/markers
(visualization_msgs/MarkerArray for RViz, firefight_ros/markers.py; drawn only while someone
subscribes) and its health on /diagnostics once a second (firefight_ros/diagnostics.py). Hears
every /firefight/uav_<i>/command (docs/interfaces.md). It starts the episode once every node of the topic map has matched (or fails
after `start_timeout_s`), so no command is lost to discovery. With `trace_file` it also hears every
agent topic and writes the episode's trace in the in-process format (firefight/runtime/trace.py), so
`firefight diff` compares a graph run with `firefight sim`. At the end it writes `result_file`
(the metrics of `firefight sim` and the transport's figures) and logs the metrics.

Services (a stock type, firefight_ros/services.py): /firefight/sim/inject_fire,
inject_failure, inject_link and reset. A link cut goes out in the world states (`links_cut`); the
receivers' transport drops what the link carries (firefight/runtime/links.py). Each request is checked by
the host (SimulatorHost.request) and answered accepted + message; one with `at_step` is applied
at that step in lockstep, so an injected graph run is the in-process run with the same injections
(`firefight sim --inject`). Requests may come before the episode starts: the host is reset at
construction so they are judged on the episode's layout, and the start replays them.

Parameters (read-only; ros2_ws/params.yaml): suite, scenario_file, levels_file, seed, flight_mode,
mode (lockstep | realtime), lockstep_timeout_s, realtime_factor, start_timeout_s, trace_file,
result_file, method (the label in the metrics), exit_when_done, trace_drain_s, inject_file.
"""

from __future__ import annotations

import json
import os
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from firefight_msgs_json import EpisodeLayout, MessageError, UavCommand, WorldState, decode, encode
from firefight_msgs_json.ordering import StreamOrder, new_boot_id
from firefight_msgs_json.topics import (CLOCK, CLOCK_QOS, SERVICES, TopicMap, command_topic, layout_topic,
                                        world_topic)
from firefight_ros.diagnostics import DIAGNOSTICS, DIAGNOSTICS_QOS, OK, PERIOD_S, WARN, status_array
from firefight_ros.markers import MARKERS, MARKERS_QOS, MarkerScene
from firefight_ros.params import ParameterError, declare, declare_path, declare_world
from firefight_ros.qos import profile
from firefight_ros.run import main_for
from firefight_ros.services import RequestError, SetParameters, reply, request_fields
from firefight.runtime.links import FallbackCounter
from firefight.runtime.trace import GraphTrace
from sim_node.host import SimulatorHost
from sim_node.injections import InjectionError, as_item, load_injections
from sim_node.lockstep import MODES, Lockstep


def peak_rss_mb() -> float:
    """This process's resident-memory high-water mark (VmHWM; getrusage's ru_maxrss would carry
    over the launcher's own from before exec)."""
    try:
        for line in open("/proc/self/status"):
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


class SimNode(Node):
    def __init__(self, node_name: str | None = None, **kwargs):
        super().__init__(node_name or "sim_node", **kwargs)
        self.created = time.monotonic()
        self.scenario, self.levels = declare_world(self)
        seed = declare(self, "seed", 0, "the episode's layout seed (evaluation uses 0..N-1)")
        flight_mode = declare(self, "flight_mode", "planned", "planned (around no-fly zones) or direct")
        mode = declare(self, "mode", "lockstep", f"one of {', '.join(MODES)}")
        timeout = self._number("lockstep_timeout_s", 5.0, "lockstep: wall seconds to wait for a step's commands")
        factor = self._number("realtime_factor", 1.0, "realtime: sim seconds per wall second")
        self.start_timeout = self._number("start_timeout_s", 120.0, "wall seconds to wait for every node to "
                                                                    "match before starting; 0 waits for ever")
        self.drain_s = self._number("trace_drain_s", 5.0, "wall seconds to wait at the end for the step "
                                                          "messages still in flight (trace_file)")
        self.trace_file = declare_path(self, "trace_file", "write the episode's trace (JSON lines) here")
        self.result_file = declare_path(self, "result_file", "write the metrics and the transport's figures here")
        self.method = declare(self, "method", "graph", "the method label in the metrics (scripted, hmappo, ...)")
        self.exit_when_done = declare(self, "exit_when_done", False, "stop spinning when the episode ends")
        inject_file = declare(self, "inject_file", "", "injections to apply (YAML list, as firefight sim --inject)")
        if mode not in MODES:
            raise ParameterError(f"parameter mode is {mode!r}: expected one of {', '.join(MODES)}")
        if timeout <= 0 or factor <= 0:
            raise ParameterError(f"parameters lockstep_timeout_s ({timeout}) and realtime_factor ({factor}) "
                                 f"must be > 0")
        if not isinstance(seed, int) or seed < 0:
            raise ParameterError(f"parameter seed is {seed!r}: a seed is a non-negative integer")
        if flight_mode not in ("planned", "direct"):
            raise ParameterError(f"parameter flight_mode is {flight_mode!r}: expected planned or direct")
        try:
            self.file_injections = load_injections(inject_file, self.scenario) if inject_file else []
        except InjectionError as e:
            raise ParameterError(f"parameter inject_file: {e}") from None
        host = SimulatorHost(self.scenario, flight_mode, new_boot_id(), injections=self.file_injections)
        try:  # the episode's layout now, so requests before the start are judged on it
            host.reset(seed)
        except InjectionError as e:
            raise ParameterError(f"parameter inject_file: {e}") from None
        self.lock = Lockstep(host, mode, timeout, factor)
        self.fallbacks = FallbackCounter(self.levels, self.scenario)  # the metrics' link_fallbacks
        self.seed = seed
        self.topics = TopicMap(self.scenario)
        self.order = StreamOrder()
        self.malformed = 0
        self.out = {t.name: self.create_publisher(String, t.name, profile(t.qos))
                    for t in self.topics.publications("sim") if t.message is not None}
        self.clock_pub = self.create_publisher(ClockMsg, CLOCK, profile(CLOCK_QOS))
        self.scene = MarkerScene(self.scenario.events.new_hotspot_intensity, self.scenario.time.dt_s)
        self.markers = self.create_publisher(MarkerArray, MARKERS, profile(MARKERS_QOS))
        self.diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS, profile(DIAGNOSTICS_QOS))
        self.command_subs = [self.create_subscription(String, command_topic(i), self.on_command,
                                                      profile(self.topics.by_name[command_topic(i)].qos, reader=True))
                             for i in range(self.scenario.n_uavs)]
        self.injection_services = [self.create_service(SetParameters, name, lambda rq, rs, k=kind: self.on_request(k, rq, rs))
                         for kind, name in SERVICES.items()]
        self.trace = None
        if self.trace_file:  # the recorder hears every agent topic, commands included
            self.trace = GraphTrace(self.scenario, self.levels, self.lock.host.sim)
            self.record_subs = [self.create_subscription(String, t.name, lambda m, k=t.message: self.on_heard(k, m),
                                                         profile(t.qos, reader=True))
                                for t in self.topics.firefight_topics()
                                if t.publisher != "sim" and t.message is not UavCommand]
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)  # timeouts in wall time, whatever /clock says
        self.finished = Future() if self.exit_when_done else None
        self.failed = False
        self.step_timer = None
        self.waited_log = 0.0
        self.start_timer = self.create_timer(0.1, self.wait_for_graph, clock=self.steady)
        self.create_timer(PERIOD_S, self.report_health, clock=self.steady)
        self.get_logger().info(f"sim: suite {self.scenario.name}, seed {seed}, {mode}, waiting for "
                               f"{1 + self.scenario.n_bases + self.scenario.n_uavs} agent nodes")

    def _number(self, name: str, default: float, description: str) -> float:
        self.declare_parameter(name, default, ParameterDescriptor(description=description, read_only=True,
                                                                  dynamic_typing=True))
        value = self.get_parameter(name).value
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0:
            raise ParameterError(f"parameter {name} is {value!r}: expected a non-negative number ({description})")
        return float(value)

    # ------------------------------------------------------------------ start-up
    def unmatched(self) -> list[str]:
        """What the graph still lacks: every topic's publisher and subscribers, and this node's own
        publishers and subscriptions matched."""
        missing = []
        agents = 1 + self.scenario.n_bases + self.scenario.n_uavs
        for name in (layout_topic(), world_topic()):
            n = self.out[name].get_subscription_count()
            if n < agents:
                missing.append(f"{name}: {n} of {agents} subscribers matched")
        for i, sub in enumerate(self.command_subs):
            if sub.get_publisher_count() < 1:
                missing.append(f"{command_topic(i)}: no publisher matched (uav_{i})")
        for t in self.topics.firefight_topics():
            if t.publisher == "sim":
                continue
            need = len(t.subscribers) + (self.trace is not None and "sim" not in t.subscribers)
            pubs, subs = self.count_publishers(t.name), self.count_subscribers(t.name)
            if pubs < 1 or subs < need:
                missing.append(f"{t.name}: {pubs} publisher(s) ({t.publisher}), {subs} of {need} subscribers")
        return missing

    def wait_for_graph(self) -> None:
        missing = self.unmatched()
        waited = time.monotonic() - self.created
        if not missing:
            self.start_timer.cancel()
            self.start(waited)
        elif self.start_timeout and waited > self.start_timeout:
            self.start_timer.cancel()
            self.get_logger().error(f"sim: the graph did not match within {self.start_timeout:.0f} s; missing: "
                                    + "; ".join(missing))
            self.failed = True
            self._finish_future()
        elif waited - self.waited_log > 5.0:
            self.waited_log = waited
            self.get_logger().info(f"sim: waiting for the graph ({waited:.0f} s): {len(missing)} missing, e.g. "
                                   f"{missing[0]}")

    def start(self, waited: float) -> None:
        self.startup_s = waited
        self.started_unix = time.time()
        out = self.lock.start(self.seed, time.monotonic())
        self.fallbacks.reset()
        if self.trace is not None:
            self.trace.start(out)
        self.publish(out)
        period = self.lock.timeout_s if self.lock.mode == "lockstep" else self.lock.period_s
        self.step_timer = self.create_timer(period, self.on_step_timer, clock=self.steady)
        self.get_logger().info(f"sim: every node matched after {waited:.2f} s; episode {self.lock.host.layout.episode_id}"
                               f" started ({self.scenario.step_limit} steps at most)")

    # ------------------------------------------------------------------ stepping
    def publish(self, msgs: list) -> None:
        for m in msgs:
            if isinstance(m, EpisodeLayout):
                self.scene.reset(m)
            elif isinstance(m, WorldState):
                self.fallbacks.world(m)
                if self.scene.fresh or self.markers.get_subscription_count():  # drawn for viewers only
                    self.markers.publish(self.scene.array(m))
            self.out[self.topics.topic_of(m)].publish(String(data=encode(m).decode()))
        sim_s = self.lock.t * self.scenario.time.dt_s
        self.clock_pub.publish(ClockMsg(clock=Time(sec=int(sim_s), nanosec=int((sim_s % 1) * 1e9))))
        self.lock.published(time.monotonic())

    def on_command(self, msg: String) -> None:
        try:
            self.take_command(msg)
        except Exception as e:  # a fault of ours, not bad input: keep the node and the episode
            self.get_logger().error(f"sim: could not take a command: {type(e).__name__}: {e}")

    def take_command(self, msg: String) -> None:
        try:
            cmd = decode(msg.data, UavCommand)
        except MessageError as e:
            self.malformed += 1
            self.get_logger().warning(f"sim: dropped a command: {e}")
            return
        why = self.order.check(cmd)
        if why:
            self.malformed += 1
            self.get_logger().warning(f"sim: dropped {why}")
            return
        if self.trace is not None:
            self.trace.heard(cmd)
        if self.lock.hear(cmd, time.monotonic()):
            self.order.take(cmd)
        if self.lock.mode == "lockstep" and self.lock.due(time.monotonic()):
            self.advance()

    # ------------------------------------------------------------------ services
    def on_request(self, kind: str, request, response):
        try:
            accepted, message = self.take_request(kind, request_fields(request))
        except RequestError as e:
            accepted, message = False, f"{kind}: {e}"
        except Exception as e:  # a fault of ours, not bad input: keep the node and the episode
            accepted, message = False, f"{kind}: internal error {type(e).__name__}: {e}"
            self.get_logger().error(f"sim: could not take a {kind} request: {message}")
        if accepted:  # one severity per call site (rclpy refuses two)
            self.get_logger().info(f"sim: {kind} request accepted: {message}")
        else:
            self.get_logger().warning(f"sim: {kind} request refused: {message}")
        return reply(response, accepted, message)

    def take_request(self, kind: str, fields: dict) -> tuple[bool, str]:
        host = self.lock.host
        if kind != "reset":
            return host.request(kind, fields)
        if set(fields) - {"suite", "seed"} or not isinstance(fields.get("seed"), int) or fields["seed"] < 0:
            return False, "reset: give `seed` (a non-negative integer) and optionally `suite`, nothing else"
        why = host.reset_refusal(str(fields.get("suite", "")))
        if why is None and self.trace is not None:
            why = "this node records one episode to trace_file; a reset would mix two"
        if why is None and not self.lock.running and self.step_timer is None:
            why = "the episode has not started yet; it starts once every node has matched"
        if why is None and self.finished is not None and self.finished.done():
            why = "the episode is over and this node ends with it (exit_when_done)"
        if why:
            return False, f"reset: {why}"
        host.injections = list(self.file_injections)
        self.seed = fields["seed"]
        self.destroy_timer(self.step_timer)
        self.start(self.startup_s)
        return True, f"reset: episode {host.layout.episode_id} started"

    def on_heard(self, kind, msg: String) -> None:
        try:
            self.trace.heard(decode(msg.data, kind))
        except MessageError as e:
            self.get_logger().warning(f"sim: the recorder dropped a message: {e}")
        except Exception as e:
            self.get_logger().error(f"sim: the recorder could not take a message: {type(e).__name__}: {e}")

    def on_step_timer(self) -> None:
        if self.lock.running and (self.lock.mode == "realtime" or self.lock.due(time.monotonic())):
            self.advance()

    def advance(self) -> None:
        t = self.lock.t
        out = self.lock.advance(time.monotonic())
        if self.lock.timeouts and self.lock.timeouts[-1][0] == t:
            self.get_logger().warning(f"sim: lockstep timeout at step {t}: no command from "
                                      f"{', '.join(f'uav_{i}' for i in self.lock.timeouts[-1][1])}; "
                                      f"their commands in force stand")
        if self.trace is not None:
            self.trace.stepped(self.lock.host.last_commands)
            self.trace.published(out)
        self.publish(out)
        if self.lock.mode == "lockstep":
            self.step_timer.reset()
        if self.lock.t % 100 == 0:
            self.get_logger().info(f"sim: step {self.lock.t}")
        if self.lock.done:
            self.step_timer.cancel()
            self.ended = time.monotonic()
            self.drain_timer = self.create_timer(0.05, self.drain, clock=self.steady)

    def report_health(self) -> None:
        lock, host = self.lock, self.lock.host
        timed_out = bool(lock.running and lock.timeouts and lock.timeouts[-1][0] == lock.t - 1)
        message = (f"lockstep timeout at step {lock.t - 1}" if timed_out else
                   f"step {lock.t}" if lock.running else "waiting for the graph" if self.step_timer is None else
                   "episode over")
        self.diagnostics.publish(status_array(self.get_clock().now().to_msg(), "sim", WARN if timed_out else OK,
                                              message, {
            "episode": host.layout.episode_id, "step": lock.t, "mode": lock.mode,
            "lockstep_timeouts": len(getattr(lock, "timeouts", [])), "missed_commands": host.missed,
            "rejected_commands": host.rejected, "malformed_commands": self.malformed,
            "links_cut": " ".join(host.links_cut) or "none", "link_fallbacks": sum(self.fallbacks.counts.values())}))

    # ------------------------------------------------------------------ the end
    def drain(self) -> None:
        """Wait for the step messages still in flight (the recorder), then report."""
        if self.trace is not None and self.trace.missing() and time.monotonic() - self.ended < self.drain_s:
            return
        self.drain_timer.cancel()
        self.report()

    def report(self) -> None:
        metrics = self.lock.metrics(self.method)
        if self.lock.host.schedule.links:
            metrics["link_fallbacks"] = dict(self.fallbacks.counts)
        graph = self.lock.stats()
        graph.update(sim_wait_s=self.startup_s, episode_started_unix=self.started_unix, malformed_commands=self.malformed,
                     peak_rss_mb=peak_rss_mb(),
                     injections=[as_item(i) for i in self.lock.host.injections])  # replay: firefight sim --inject
        if self.trace is not None:
            graph["trace_messages_missing"] = self.trace.missing()
            self.trace.write(self.trace_file)
        if self.result_file:
            with open(self.result_file + ".tmp", "w") as f:
                json.dump({"metrics": metrics, "graph": graph}, f, indent=2)
            os.replace(self.result_file + ".tmp", self.result_file)
        self.get_logger().info(
            f"sim: episode over after {metrics['steps']} steps, J {metrics['J']:.4g}, containment "
            f"{metrics['containment_pct']:.2f} %, {graph['lockstep_timeouts']} lockstep timeouts, tick latency "
            f"median {graph['tick_latency_ms_median'] or 0:.1f} ms")
        self._finish_future()

    def _finish_future(self) -> None:
        if self.finished is not None and not self.finished.done():
            self.finished.set_result(True)

    def exit_code(self) -> int:
        return 1 if self.failed else 0


main = main_for(SimNode)

if __name__ == "__main__":
    main()
