"""The node graph's logic without ROS: agents behind their inboxes reach the bus's episode exactly,
whatever order the streams interleave in; the inbox refuses bad, duplicate and stale messages
without changing its agent; a restarted agent resumes from the latched messages."""

import json

import numpy as np
import pytest

from base_node.agent import BaseAgent
from firefight_msgs_json import BaTask, CcaAssignment, UavStatus, WorldState, encode
from firefight_msgs_json.ordering import StreamOrder
from firefight_msgs_json.topics import TopicMap
from graphkit import ShuffledGraph, lines_equal
from firefight.runtime.env import HierarchicalEnv
from firefight.runtime.inbox import AgentInbox
from firefight.runtime.runner import random_masked, run_hierarchy, scripted
from sim_node.scenario import load_scenario
from simkit import scenario as user_scenario
from uav_node.agent import UavAgent


def _bus_lines(env, method, seed, tmp_path):
    path = tmp_path / "bus.jsonl"
    result = run_hierarchy(env, method, seed, trace=path)
    return [json.loads(line) for line in path.read_text().splitlines()], result.metrics


@pytest.mark.parametrize("suite, make, seed", [("static", scripted, 0), ("dynamic-high", scripted, 1),
                                               ("dynamic-high", random_masked, 2)])
def test_any_interleaving_of_the_streams_gives_the_bus_episode(suite, make, seed, tmp_path):
    """Two random interleavings per case; dynamic-high (its first 80 min) has events every few
    steps, so the CCA and the BAs decide off their rhythm, and failures."""
    sc = load_scenario(suite) if suite == "static" else user_scenario(tmp_path, suite, time={"step_limit_min": 80})
    env = HierarchicalEnv(sc)
    method = make(env.caps)
    bus, metrics = _bus_lines(env, method, seed, tmp_path)
    off_rhythm = [line["step"] for line in bus if "cca" in line["decided"] and line["step"] % 6]
    assert suite == "static" or len(off_rhythm) >= 5
    for trial in range(2):
        graph = ShuffledGraph(sc, method.policies, method.greedy, np.random.default_rng(trial))
        lines = graph.run(seed)
        assert lines_equal(bus, lines) is None
        assert graph.notes == [] and graph.lock.timeouts == []
        assert graph.host.missed == graph.host.rejected == 0


def _env_after(steps, seed=0):
    env = HierarchicalEnv(load_scenario("static"))
    env.use(scripted(env.caps).policies, True)
    env.reset(seed)
    from simkit import hierarchy_step
    while env.t < steps:
        list(hierarchy_step(env))
    return env


def test_the_inbox_refuses_bad_duplicate_and_stale_messages_and_keeps_its_state():
    env = _env_after(3)
    ua = UavAgent(4, env.scenario, env.levels, scripted(env.caps).policies["ua"])
    inbox = AgentInbox(ua)
    assert inbox.offer(encode(env.host.layout), type(env.host.layout)).notes[0][0] == "info"
    world = env.host.world
    r = inbox.offer(encode(world), WorldState)
    assert ua.t == 3 and not r.published  # step 3 is not a BA step: it waits for no task... but it joined
    # mid-episode: it waits for its base's latched task first
    task = env.host.outbox.make(BaTask, 2, episode_id=world.episode_id, base=1, uav=4, hotspot=2, drops_at_tasking=0)
    task.sender = "ba_1"
    r = inbox.offer(encode(task), BaTask)
    assert len(r.published) == 2 and ua.task == 2 and inbox.decided_step == 3
    before = (ua.task, ua.t, inbox.decided_step)
    bad = [
        (b'{"schema": "firefight/ba_task"', BaTask, "not valid JSON"),
        (encode(task).replace(b'"hotspot":2', b'"hotspot":"two"'), BaTask, "$.hotspot"),
        (encode(task), BaTask, "a duplicate"),
        (encode(world), WorldState, "a duplicate"),
    ]
    wrong_uav = env.host.outbox.make(BaTask, 2, episode_id=world.episode_id, base=1, uav=5, hotspot=2,
                                     drops_at_tasking=0)
    wrong_uav.sender = "ba_1"
    bad.append((encode(wrong_uav), BaTask, "field `$.uav` is 5, this is UAV 4"))
    for data, kind, reason in bad:
        r = inbox.offer(data, kind)
        assert not r.published and r.notes and r.notes[0][0] == "warn" and reason in r.notes[0][1], r.notes
        assert (ua.task, ua.t, inbox.decided_step) == before
    assert inbox.malformed == 2 and inbox.refused == 3


def test_stream_order_takes_a_restarted_sender_and_refuses_an_old_one():
    order = StreamOrder()
    m = lambda boot, seq: UavStatus(schema=UavStatus.SCHEMA, sender="uav_1", boot_id=boot, seq=seq, step=0,
                                    episode_id="e", uav=1, base=0, status=0, fuel_kg=1.0, water_kg=0.0,
                                    hotspot=-1, drops_at_tasking=0)

    def take(msg):
        why = order.check(msg)
        if why is None:
            order.take(msg)
        return why
    assert take(m(100, 7)) is None
    assert "a duplicate" in take(m(100, 7))
    assert "stale" in take(m(100, 3))
    assert order.check(m(10**18, 1)) is None       # not taken (say the receiver refused it) ...
    assert take(m(200, 1)) is None                 # ... so it moved nothing: a restart, seq from 1 again
    assert "earlier boot" in take(m(100, 8))
    task = BaTask(schema=BaTask.SCHEMA, sender="ba_0", boot_id=1, seq=5, step=0, episode_id="e", base=0, uav=2,
                  hotspot=1, drops_at_tasking=0)
    other = BaTask(schema=BaTask.SCHEMA, sender="ba_0", boot_id=1, seq=4, step=0, episode_id="e", base=0, uav=3,
                   hotspot=1, drops_at_tasking=0)
    assert take(task) is None and take(other) is None  # one stream per UAV's task topic


def test_messages_before_the_layout_are_held_until_it_arrives():
    env = _env_after(0)
    ua = UavAgent(0, env.scenario, env.levels, scripted(env.caps).policies["ua"])
    inbox = AgentInbox(ua)
    world = env.log.messages[1]
    assert isinstance(world, WorldState) and world.step == 0
    task = next(m for m in env.log.messages if isinstance(m, BaTask) and m.uav == 0) if any(
        isinstance(m, BaTask) for m in env.log.messages) else None
    r = inbox.offer(encode(world), WorldState)
    assert not r.published and ua.t == -1 and len(inbox.held) == 1
    r = inbox.offer(encode(env.host.layout), type(env.host.layout))
    assert ua.t == 0 and not inbox.held and not r.published  # step 0 is a BA step: waits for its task
    assert task is None


def test_a_restarted_base_takes_its_uavs_tasks_back_from_their_status():
    """A fresh BaseAgent behind an inbox, given only the latched messages (layout, world state, the
    CCA's assignment, its UAVs' statuses), holds the tasks the running one does, and decides the
    same at its next step."""
    from simkit import hierarchy_step
    sc = load_scenario("static")
    env = HierarchicalEnv(sc)
    method = scripted(env.caps)
    env.use(method.policies, True)
    env.reset(0)
    last = {}

    def advance():
        list(hierarchy_step(env))
        for m in env.finished_log.messages:
            last[type(m) if isinstance(m, CcaAssignment) else (type(m), getattr(m, "uav", None))] = m

    j, checked, tasked = 1, 0, 0
    while env.t < 60:
        advance()
        if env.t not in (21, 37, 45):  # joins at an odd step, decides at the next (a BA step)
            continue
        fresh = BaseAgent(j, sc, env.levels, method.policies["ba"], True, boot_id=99)
        inbox = AgentInbox(fresh)
        mine = [int(i) for i in np.flatnonzero(env.home == j)]
        heard = [env.host.world, last[CcaAssignment]] + [last[(UavStatus, i)] for i in mine]
        if checked == 1:  # the statuses first, then the world state (any order after the layout)
            heard = heard[2:] + heard[:2]
        for m in [env.host.layout] + heard:
            r = inbox.offer(encode(m), type(m))
            assert not [n for n in r.notes if n[0] == "warn"], r.notes
        assert np.array_equal(fresh.tasks[mine], env.bas[j].tasks[mine])
        assert np.array_equal(fresh.task_drops[mine], env.bas[j].task_drops[mine])
        tasked += int((fresh.tasks[mine] >= 0).sum())
        assert inbox.decided_step < 0 and not r.published  # step t is not a BA step
        advance()                                          # the running hierarchy does step t
        r = inbox.offer(encode(env.host.world), WorldState)
        advance()                                          # ... and step t + 1, a BA step
        live = [m for m in env.finished_log.messages if m.sender == f"ba_{j}"]
        assert len(r.published) == len(live) == len(mine) + 1
        for mine_msg, theirs in zip(r.published, live):
            a, b = json.loads(encode(mine_msg)), json.loads(encode(theirs))
            for k in ("boot_id", "seq"):
                a.pop(k), b.pop(k)
            assert a == b
        checked += 1
    assert checked == 3 and tasked >= 3


def test_topic_map_names_every_route_of_the_bus():
    sc = load_scenario("static")
    topics = TopicMap(sc)
    assert topics.topic_of(UavStatus(schema=UavStatus.SCHEMA, sender="uav_3", boot_id=1, seq=1, step=0,
                                     episode_id="e", uav=3, base=0, status=0, fuel_kg=1.0, water_kg=0.0,
                                     hotspot=-1, drops_at_tasking=0)) == "/firefight/uav_3/status"
    assert [t.name for t in topics.subscriptions("uav_3")] == [
        "/clock", "/firefight/layout", "/firefight/world_state", "/firefight/uav_3/task"]
    assert [t.name for t in topics.publications("ba_0")] == [
        "/firefight/ba_0/summary"] + [f"/firefight/uav_{i}/task" for i in range(4)]
    assert [t.name for t in topics.subscriptions("sim")] == [f"/firefight/uav_{i}/command" for i in range(10)]
    assert all(t.qos.reliable for t in topics.topics)
    assert {t.name for t in topics.topics if not t.qos.transient_local} == {"/clock", "/firefight/events"}


def test_a_short_user_scenario_keeps_the_suite_capacities(tmp_path):
    sc = user_scenario(tmp_path, time={"step_limit_min": 5})
    assert sc.step_limit == 30 and sc.name == "test"
