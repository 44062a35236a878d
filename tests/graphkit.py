"""The node graph's logic without ROS: the simulator's lockstep rule, every agent behind its inbox
and a transport that keeps each (receiver, topic) stream in order, as DDS does, but interleaves
the streams at random. What the ROS nodes add to this is only the DDS plumbing."""

from __future__ import annotations

from base_node.agent import BaseAgent
from command_center_node.agent import CommandCentreAgent
from firefight_msgs_json import decode, encode
from firefight_msgs_json.topics import TopicMap
from firefight.levels.config import load_levels
from firefight.runtime.inbox import AgentInbox
from firefight.runtime.trace import GraphTrace
from sim_node.host import SimulatorHost
from sim_node.lockstep import Lockstep
from uav_node.agent import UavAgent


def per_agent(policies, level, i):
    p = policies[level]
    return p[i] if isinstance(p, (list, tuple)) else p


class ShuffledGraph:
    def __init__(self, scenario, policies, greedy, rng, levels=None):
        self.levels = levels or load_levels()
        self.scenario = scenario
        self.host = SimulatorHost(scenario)
        self.lock = Lockstep(self.host, "lockstep", timeout_s=1e9)
        agents = [CommandCentreAgent(scenario, self.levels, per_agent(policies, "cca", 0), greedy, boot_id=11)]
        agents += [BaseAgent(j, scenario, self.levels, per_agent(policies, "ba", j), greedy, boot_id=12)
                   for j in range(scenario.n_bases)]
        agents += [UavAgent(i, scenario, self.levels, per_agent(policies, "ua", i), greedy, boot_id=13)
                   for i in range(scenario.n_uavs)]
        self.agents = {a.name: a for a in agents}
        self.inboxes = {a.name: AgentInbox(a) for a in agents}
        self.topics = TopicMap(scenario)
        self.trace = GraphTrace(scenario, self.levels, self.host.sim)
        self.rng = rng
        self.streams: dict[tuple, list] = {}
        self.notes: list = []

    def publish(self, msgs, sender: str) -> None:
        for m in msgs:
            topic = self.topics.by_name[self.topics.topic_of(m)]
            data = encode(m)
            for rx in topic.subscribers:
                self.streams.setdefault((rx, topic.name), []).append((data, type(m)))
            if sender != "sim":
                self.trace.heard(decode(data, type(m)))

    def deliver(self, rx: str, data: bytes, kind) -> None:
        if rx == "sim":
            self.lock.hear(decode(data, kind), 0.0)
            if self.lock.due(0.0):
                out = self.lock.advance(0.0)
                self.trace.stepped(self.host.last_commands)
                self.trace.published(out)
                self.publish(out, "sim")
            return
        result = self.inboxes[rx].offer(data, kind)
        self.notes += [n for n in result.notes if n[0] == "warn"]
        self.publish(result.published, rx)

    def step_once(self) -> bool:
        live = [k for k, q in self.streams.items() if q]
        if not live:
            return False
        key = live[self.rng.integers(len(live))]
        data, kind = self.streams[key].pop(0)
        self.deliver(key[0], data, kind)
        return True

    def run(self, seed: int, max_deliveries: int = 10**7) -> list[dict]:
        out = self.lock.start(seed, 0.0)
        self.trace.start(out)
        self.publish(out, "sim")
        n = 0
        while self.step_once():
            n += 1
            assert n < max_deliveries
        assert self.host.done, f"stalled at step {self.host.t}"
        return self.trace.lines()


def lines_equal(a: list[dict], b: list[dict]):
    """None if two traces are equal but for transport fields, else the first divergence."""
    import json

    from sim_node.tracediff import _walk
    a, b = json.loads(json.dumps(a)), json.loads(json.dumps(b))  # as written to the trace files
    if len(a) != len(b):
        return ("length", len(a), len(b))
    for x, y in zip(a, b):
        found = _walk(x, y, "")
        if found:
            return (x["step"],) + found
    return None


def sha(lines):
    import hashlib
    import json
    return hashlib.sha256("".join(json.dumps(line) for line in lines).encode()).hexdigest()
