"""Bad input never changes an agent: every kind of bad message, of every message type each
kind of agent hears, is refused with the reason, and the agent then decides exactly as the bus's own
agent does at every later step. The agents run behind their inboxes as the nodes run them, fed
the bus's messages in bus order ('shadows'); the ROS side of the same path (decode in a callback,
log, keep spinning) is tests/test_graph_lifecycle.py's composed-graph case, and the simulator
node's services are tests/test_graph_inject.py's."""

import json

import pytest

from base_node.agent import BaseAgent
from command_center_node.agent import CommandCentreAgent
from firefight_msgs_json import (BaSummary, BaTask, CcaAssignment, EpisodeLayout, Event, UavStatus, WorldState,
                                 encode)
from firefight_msgs_json.topics import TopicMap
from firefight.runtime.env import LEVELS, HierarchicalEnv
from firefight.runtime.inbox import AgentInbox
from firefight.runtime.links import receivers
from firefight.runtime.runner import TRANSPORT_FIELDS, scripted
from sim_node.scenario import load_scenario
from uav_node.agent import UavAgent

BAD_AT = 13  # the bad messages arrive before step 13's (the CCA decides at 12, the BAs at 12 and 14)

# per message type: (field, value, what the refusal names) for an out-of-range value and for an unknown id
OUT_OF_RANGE = {EpisodeLayout: ("source_quality", None, "$.source_quality"),
                WorldState: ("uav_status", None, "$.uav_status"),
                CcaAssignment: ("hotspot_id", None, "$.hotspot_id"),
                BaSummary: ("mean_fuel_ratio", 3.0, "$.mean_fuel_ratio"),
                BaTask: ("hotspot", 99, "`$.hotspot` is 99"),
                UavStatus: ("status", 99, "$.status"),
                Event: ("step", -4, "$.step")}
UNKNOWN_ID = {EpisodeLayout: ("uav_home", None, "uav_home[0]"),
              WorldState: ("uav_x", None, "`$.uav_x` has"),
              CcaAssignment: ("base", None, "base 7"),
              BaSummary: ("base", 9, "`$.base` is 9"),
              BaTask: ("uav", 99, "`$.uav` is 99"),
              UavStatus: ("uav", 99, "`$.uav` is 99"),
              Event: ("sender", "uav_77", None)}


def corrupt(msg, field, value):
    d = json.loads(encode(msg))
    d["seq"] += 1000  # a new message of the stream, so that its content is what is refused
    if isinstance(msg, WorldState):
        d["step"] += 1  # ... and a world state of the next step
    if value is None:  # list fields: break the first entry (or the length) in the field's own way
        v = d[field]
        value = {"source_quality": [1.5] + v[1:], "uav_status": [99] + v[1:], "hotspot_id": [-1] + v[1:],
                 "uav_home": [9] + v[1:], "uav_x": v[:-1], "base": [7] + v[1:]}[field]
        if field == "uav_x":  # a UAV fewer everywhere, so only the count is wrong
            for k in list(d):
                if k.startswith("uav_") and isinstance(d[k], list):
                    d[k] = d[k][:-1]
            return json.dumps(d)
    d[field] = value
    return json.dumps(d)


def bad_versions(msg):
    """(payload, what the note says) for every kind of bad input on this message's topic; the
    message itself was the last one taken from its stream."""
    good = json.loads(encode(msg))
    kind = type(msg)
    out = [(encode(msg)[:-7], "not valid JSON"),
           (json.dumps({**good, "schema": "firefight/uav_command"}), "field `$.schema` is 'firefight/uav_command'"),
           (json.dumps({**good, "version": 1}), "field `$.version` is 1"),
           (encode(msg), "a duplicate"),
           (json.dumps({**good, "seq": good["seq"] - 1}), "stale"),
           (json.dumps({**good, "boot_id": 0}), "from an earlier boot")]
    for table in (OUT_OF_RANGE, UNKNOWN_ID):
        field, value, says = table[kind]
        if says is not None:
            out.append((corrupt(msg, field, value), says))
    return out


def shadow_of(name, env):
    sc, lv = env.scenario, env.levels
    policy = scripted(env.caps).policies
    if name == "cca":
        agent = CommandCentreAgent(sc, lv, policy["cca"])
    elif name.startswith("ba_"):
        agent = BaseAgent(int(name[3:]), sc, lv, policy["ba"])
    else:
        agent = UavAgent(int(name[4:]), sc, lv, policy["ua"])
    return AgentInbox(agent)


def plain(msg):
    return {k: v for k, v in json.loads(encode(msg)).items() if k not in TRANSPORT_FIELDS}


@pytest.mark.parametrize("name", ["cca", "ba_1", "uav_4"])
def test_every_kind_of_bad_input_on_every_topic_is_refused_and_changes_nothing(name):
    sc = load_scenario("static")
    env = HierarchicalEnv(sc)
    method = scripted(env.caps)
    env.use(method.policies, method.greedy)
    env.reset(0)
    inbox = shadow_of(name, env)
    kinds = {t.message for t in TopicMap(sc).subscriptions(name) if t.message is not None}
    latest = {}
    tried = set()
    compared = 0
    pending = list(env.log.messages)  # the layout and world state 0
    while not env.done and env.t < BAD_AT + 13:
        for level in LEVELS:
            agents = env.agents[level]
            env.act(level, {t.agent: agents[t.agent].choose(t) for t in env.observe(level)})
        log = env.finished_log
        step_msgs = pending + [m for m in log.messages if m not in pending]
        pending = list(env.log.messages)  # the next step's world state, already delivered on the bus
        if log.step == BAD_AT:
            for kind in sorted(kinds, key=lambda k: k.SCHEMA):
                assert kind in latest or kind is Event, f"{name} heard no {kind.SCHEMA} before step {BAD_AT}"
                msg = latest.get(kind) or env.host.outbox.make(Event, BAD_AT - 1, episode_id=env.host.layout.episode_id,
                                                               causes=["new_hotspot"])
                for data, says in bad_versions(msg):
                    if kind is Event and says in ("a duplicate", "stale", "from an earlier boot"):
                        continue  # no event was taken to be duplicated
                    r = inbox.offer(data, kind)
                    assert not r.published, (kind.SCHEMA, says)
                    assert any(sev == "warn" and says in text for sev, text in r.notes), (kind.SCHEMA, says, r.notes)
                    tried.add((kind, says))
        published = []
        for m in step_msgs:
            if name in receivers(m, sc.n_bases, sc.n_uavs) and not isinstance(m, Event):
                latest[type(m)] = m
                published += inbox.offer(encode(m), type(m)).published
        own = [m for m in log.messages if m.sender == name]
        assert [plain(m) for m in published] == [plain(m) for m in own], f"step {log.step}"
        compared += bool(own) and log.step >= BAD_AT
    assert compared >= 2  # it decided as the bus's agent after the bad input (the CCA at 18 and 24)
    # 8 kinds per message type (an event: 4, none was taken to repeat, any sender may send one)
    assert len(tried) == sum(4 if k is Event else 8 for k in kinds) == inbox.malformed + inbox.refused
