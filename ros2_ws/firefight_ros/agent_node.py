"""What the CCA, base and UAV nodes share: one agent of the hierarchy on the graph.

An `AgentNode` declares its parameters up front, builds its level's agent (command_center_node/,
base_node/, uav_node/ `agent.py`) with its policy, subscribes and publishes what the topic map says
(firefight_msgs_json/topics.py) and hands every message to the agent's inbox
(firefight/runtime/inbox.py), which decides when the agent's input for a step is complete. The node holds
no decision logic: it moves bytes between DDS and the inbox, publishes what the agent says, and
logs, and once a second reports its health on /diagnostics (firefight_ros/diagnostics.py). On the
topics a decision waits for, a writer whose QoS liveliness lapses is a dead peer: the inbox stops
waiting for it until it is back (`peer_lost`, `peer_back`). A
message that is malformed, stale or refused by the agent is logged with the reason and dropped; the
agent's state is unchanged. An unexpected error in a callback is logged and the node
keeps running (the simulator's lockstep timeout then covers the step).

Parameters (all read-only; `ros2_ws/params.yaml`):
  suite, scenario_file, levels_file  the scenario and levels, the same for every node of a graph
  policy                             "scripted" (default), "random", or a policy folder (firefight/policies.py)
  sample                             with a policy folder: sample the masked heads with the agent's
                                     seeded generator instead of argmax (default false)
  base_id / uav_id                   the base and UAV nodes' index
Its recurrent state and generator live in the agent; a restarted node starts them afresh.
"""

from __future__ import annotations

from functools import partial

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.logging import LoggingSeverity
from rclpy.node import Node
from std_msgs.msg import String

from firefight_msgs_json import encode
from firefight_msgs_json.ordering import new_boot_id
from firefight_msgs_json.topics import TopicMap
from firefight_ros.diagnostics import DIAGNOSTICS, DIAGNOSTICS_QOS, ERROR, OK, PERIOD_S, WARN, status_array
from firefight_ros.params import ParameterError, declare, declare_world
from firefight_ros.qos import profile
from firefight.runtime.inbox import AgentInbox
from firefight.policies import agent_policy


class AgentNode(Node):
    level = ""

    def __init__(self, default_name: str, node_name: str | None = None, **kwargs):
        super().__init__(node_name or default_name, **kwargs)
        self.scenario, self.levels = declare_world(self)
        self.policy_spec = declare(self, "policy", "scripted",
                                   "scripted, random, or a policy folder (firefight/policies.py)")
        self.sample = declare(self, "sample", False, "with a policy folder: sample the masked heads (default argmax)")
        agent_id = self.declare_agent_id()
        try:
            policy, greedy = agent_policy(self.policy_spec, self.level, agent_id, self.levels, self.scenario,
                                          self.sample)
        except ValueError as e:  # PolicyFolderError: a missing folder, an obs_spec_hash mismatch, ...
            raise ParameterError(f"parameter policy: {e}") from None
        self.agent = self.make_agent(agent_id, policy, greedy, new_boot_id())
        self.inbox = AgentInbox(self.agent)
        self.topics = TopicMap(self.scenario)
        self.out = {t.name: self.create_publisher(String, t.name, profile(t.qos))
                    for t in self.topics.publications(self.agent.name)}
        # on the topics a decision waits for, a writer whose liveliness lapses is a dead peer
        self.subs = [self.create_subscription(
            String, t.name, partial(self.on_message, t.message), profile(t.qos, reader=True),
            event_callbacks=SubscriptionEventCallbacks(liveliness=partial(self.on_liveliness, t.publisher))
            if t.qos.lease_s else None)
            for t in self.topics.subscriptions(self.agent.name) if t.message is not None]
        self.debug = self.get_logger().get_effective_level() <= LoggingSeverity.DEBUG
        self.inbox.explain = self.debug
        self.greedy = greedy
        self.errors = self.errors_reported = 0
        self.diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS, profile(DIAGNOSTICS_QOS))
        self.create_timer(PERIOD_S, self.report_health, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"{self.agent.name}: policy {self.policy_spec} ({'argmax' if greedy else 'sampled'}), "
            f"suite {self.scenario.name}; {len(self.subs)} subscriptions, {len(self.out)} publishers")

    # the level's node says which agent it hosts
    def declare_agent_id(self) -> int:
        raise NotImplementedError

    def make_agent(self, agent_id: int, policy, greedy: bool, boot: int):
        raise NotImplementedError

    def on_message(self, kind, msg: String) -> None:
        try:
            self.emit(self.inbox.offer(msg.data, kind))
        except Exception as e:  # a fault of ours, not bad input: keep the node and its state
            self.errors += 1
            self.get_logger().error(f"{self.agent.name}: could not take a {kind.SCHEMA} message: "
                                    f"{type(e).__name__}: {e}")

    def emit(self, result) -> None:
        """What the inbox says: the agent's messages, if it decided, and the notes."""
        for m in result.published:
            self.out[self.topics.topic_of(m)].publish(String(data=encode(m).decode()))
        log_notes(self.get_logger(), result.notes)
        if result.published and self.debug:
            self.get_logger().debug(result.explanation)

    def on_liveliness(self, peer: str, info) -> None:
        try:
            if info.alive_count == 0 and (info.alive_count_change < 0 or info.not_alive_count_change > 0):
                self.emit(self.inbox.peer_lost(peer))
            elif info.alive_count > 0 and info.alive_count_change > 0:
                self.emit(self.inbox.peer_back(peer))
        except Exception as e:  # a fault of ours: keep the node
            self.errors += 1
            self.get_logger().error(f"{self.agent.name}: could not take {peer}'s liveliness change: "
                                    f"{type(e).__name__}: {e}")

    def report_health(self) -> None:
        a, inbox = self.agent, self.inbox
        on_fallback = bool(a.fallback_notes) and inbox.decided_step == a.t
        if self.errors > self.errors_reported:
            level, message = ERROR, f"{self.errors - self.errors_reported} callback error(s) since the last report"
        elif on_fallback:
            level, message = WARN, a.fallback_notes[-1]
        elif inbox.lost:
            level, message = WARN, f"lost (liveliness): {', '.join(sorted(inbox.lost))}"
        else:
            level, message = OK, f"policy {self.policy_spec} loaded; last decision at step {inbox.decided_step}"
        self.errors_reported = self.errors
        self.diagnostics.publish(status_array(self.get_clock().now().to_msg(), a.name, level, message, {
            "policy": self.policy_spec, "policy_loaded": True, "decision": "argmax" if self.greedy else "sampled",
            "episode": inbox.episode or "", "step": a.t, "last_decision_step": inbox.decided_step,
            "fallbacks": a.fallbacks, "messages_malformed": inbox.malformed, "messages_refused": inbox.refused,
            "messages_cut": inbox.cut_dropped, "peers_lost": " ".join(sorted(inbox.lost)) or "none",
            "callback_errors": self.errors}))


def log_notes(log, notes) -> None:
    """The inbox's notes at their severity (rclpy wants one severity per logging call site)."""
    for severity, text in notes:
        if severity == "warn":
            log.warning(text)
        elif severity == "info":
            log.info(text)
        else:
            log.debug(text)
