"""Cut links (paper §4.2) on the in-process bus: what a cut drops, the fallbacks it engages (a base
cut off from the CCA keeps allocating within its last assignment, a UAV cut off from its base keeps
its last task and goes home when its fuel no longer allows a sortie), their count in the metrics,
and the filter the node graph's receivers run (firefight/runtime/links.py). The graph's own equality with
the bus under the same cuts is tests/test_graph_links.py."""

from types import SimpleNamespace

import msgspec
import numpy as np
import pytest

from firefight_msgs_json import BaTask
from firefight.runtime.env import LEVELS, HierarchicalEnv
from firefight.runtime.links import LinkFilter, receivers
from firefight.runtime.runner import run_hierarchy, scripted
from sim_node import core as C
from sim_node.injections import parse_injections, uav_base
from sim_node.scenario import load_scenario


@pytest.fixture(scope="module")
def static():
    return load_scenario("static")


def link(action, base, peer, at_step):
    return {"link": {"action": action, "base": base, "peer": peer, "at_step": at_step}}


def episode(scenario, items, seed=0, until=None):
    """The scripted hierarchy with these injections; yields the env after each step."""
    env = HierarchicalEnv(scenario, injections=parse_injections(items, scenario))
    method = scripted(env.caps)
    env.use(method.policies, method.greedy)
    env.reset(seed)
    while not env.done and (until is None or env.t < until):
        for level in LEVELS:
            agents = env.agents[level]
            env.act(level, {t.agent: agents[t.agent].choose(t) for t in env.observe(level)})
        yield env


def test_the_receivers_filter_judges_a_message_by_the_cuts_of_the_step_it_was_sent():
    f = LinkFilter("ba_1")
    world = lambda step, cut: SimpleNamespace(step=step, links_cut=cut)  # noqa: E731
    assert f.cut("cca", 3) is None                 # before any world state: wait for it
    f.world(world(3, ["ba_1|cca", "ba_0|uav_2"]))
    f.world(world(4, []))
    assert f.cut("cca", 3) is True and f.cut("uav_4", 3) is False and f.cut("cca", 4) is False
    assert f.cut("cca", 5) is None                 # step 5's cuts are not known yet
    assert f.cut("cca", 1) is True                 # older than every world state heard: judged on the oldest
    assert LinkFilter("ba_0").cut("uav_2", 3) is None


def test_a_base_cut_off_from_the_cca_keeps_allocating_within_its_last_assignment(static):
    cut, restore = 12, 100
    heard = moved_on = None
    new_tasks = []
    tasks = {}
    for env in episode(static, [link("cut", 1, "cca", cut), link("restore", 1, "cca", restore)], until=restore + 7):
        t = env.finished_log.step
        if t == cut - 1:
            heard = env.bas[1].assigned.copy()
        if cut <= t < restore:
            assert np.array_equal(env.bas[1].assigned, heard)   # it hears no new assignment ...
            moved_on = moved_on or not np.array_equal(env.cca.assigned, heard)
            for m in env.finished_log.messages:
                if isinstance(m, BaTask) and m.base == 1 and m.hotspot >= 0 and tasks.get(m.uav) != m.hotspot:
                    new_tasks.append(m.hotspot)
        for m in env.finished_log.messages:
            if isinstance(m, BaTask):
                tasks[m.uav] = m.hotspot
    assert moved_on                                              # ... while the CCA's moves on
    assert new_tasks and all(heard[k] == 1 for k in new_tasks)  # ... and tasks only what it last held
    assert np.array_equal(env.bas[1].assigned, env.cca.assigned)  # restored: the next assignment arrives
    regular = [s for s in range(cut, restore) if s % env.levels.intervals.cca_steps == 0]  # events add more
    assert env.bas[1].fallbacks == env.fallbacks.counts["ba_kept_assignment"] >= len(regular) > 0
    assert env.cca.fallbacks == env.fallbacks.counts["cca_kept_summary"] > 0
    assert env.fallbacks.counts["uav_kept_task"] == 0


def test_a_uav_cut_off_from_its_base_keeps_its_last_task_where_the_uncut_run_reassigns_it(static):
    cut, restore = 8, 60
    plain = {env.finished_log.step: [ua.task for ua in env.uas] for env in episode(static, [], until=restore)}
    uav = next(i for i in range(static.n_uavs) if any(plain[t][i] != plain[cut - 1][i] for t in range(cut, restore)))
    base = uav_base(static, uav)
    kept = None
    for env in episode(static, [link("cut", base, f"uav_{uav}", cut), link("restore", base, f"uav_{uav}", restore)],
                       until=restore + 2):
        t = env.finished_log.step
        if t == cut - 1:
            kept = env.uas[uav].task
            assert kept == plain[t][uav]
        if cut <= t < restore:
            assert env.uas[uav].task == kept
    assert env.uas[uav].task == env.bas[base].tasks[uav]  # restored: the base's task in force arrives
    iv = env.levels.intervals
    assert env.uas[uav].fallbacks == env.fallbacks.counts["uav_kept_task"] >= (restore - cut) // iv.ba_steps
    assert sum(a.fallbacks for a in env.uas if a.id != uav) == 0


def test_a_cut_uav_whose_fuel_runs_low_goes_home_with_its_task_unfinished(static):
    """With a short fuel range, UAV 0, cut off from its base since step 8, holds water at a lake
    for the hotspot it was tasked with before the cut; the simulator no longer accepts that sortie
    (fuel reserve), so it flies home though the hotspot still burns and its task is unchanged."""
    low = msgspec.structs.replace(static, uav=msgspec.structs.replace(static.uav, fuel_capacity_kg=1200.0))
    env0 = None
    seen = []
    for env in episode(low, [link("cut", 0, "uav_0", 8)], until=60):
        s, ua = env.sim, env.uas[0]
        tmp = np.zeros((s.geo.gdist.shape[1] + 2, 2))
        sortie = C.check_command(0, 0, C.GOTO_HOTSPOT, ua.task, s.params, s.uf, s.ui, s.hf, s.hi, s.sf, s.ei, s.geo,
                                 tmp, s.n_uav, s.n_sources, s.n_hotspots)[0] if ua.task >= 0 else None
        seen.append((env.t, int(s.ui[0, 0, C.STATUS]), ua.task, ua.task_step,
                     ua.task >= 0 and s.hi[0, ua.task, C.PRESENT] and s.hf[0, ua.task, C.INTENSITY] > 0, sortie))
        env0 = env
    home = [t for t, status, task, task_step, burning, _ in seen
            if status == C.ST_RETURNING and task >= 0 and burning and task_step < 8]
    assert home, "UAV 0 never went home with its task burning"
    t = home[0]
    before = [row for row in seen if row[0] == t - 1][0]  # the state it decided on
    assert before[1] != C.ST_RETURNING and before[2] == seen[-1][2]  # it turned home then, its task kept
    assert C.REFUSAL_NAMES[before[5]] == "fuel_reserve"             # ... because the sortie was refused for fuel
    assert env0.uas[0].fallbacks > 0


def test_link_fallbacks_are_counted_in_the_metrics_and_agree_with_the_agents(static):
    items = [link("cut", 1, "all", 10), link("restore", 1, "all", 40)]
    env = HierarchicalEnv(static, injections=parse_injections(items, static))
    m = run_hierarchy(env, scripted(env.caps), 0).metrics
    counts = m["link_fallbacks"]
    assert counts["ba_kept_assignment"] == env.bas[1].fallbacks > 0
    assert counts["cca_kept_summary"] == env.cca.fallbacks > 0
    assert counts["uav_kept_task"] == sum(a.fallbacks for a in env.uas) > 0
    assert sum(a.fallbacks for a in env.bas) == env.bas[1].fallbacks
    assert "link_fallbacks" not in run_hierarchy(HierarchicalEnv(static), scripted(env.caps), 0).metrics


def test_a_lost_peer_is_not_waited_for_and_the_agent_keeps_its_last_task(static):
    """What a node does when its base's writers lose their liveliness (a crashed base node): the UAV
    waiting for its base's task at a BA step decides on its last task at once, and notes the
    fallback; once the base is back it waits for its tasks again."""
    from firefight_msgs_json import WorldState, encode
    from firefight.runtime.inbox import AgentInbox
    from uav_node.agent import UavAgent
    env = HierarchicalEnv(static)
    method = scripted(env.caps)
    env.use(method.policies, method.greedy)
    env.reset(0)
    inbox = AgentInbox(UavAgent(4, static, env.levels, method.policies["ua"]))
    base = f"ba_{uav_base(static, 4)}"
    while env.t < 10:  # the UAV behind its inbox hears what the bus's UAV 4 hears, up to step 9
        for level in LEVELS:
            agents = env.agents[level]
            env.act(level, {t.agent: agents[t.agent].choose(t) for t in env.observe(level)})
        for m in env.finished_log.messages:
            if "uav_4" in receivers(m, static.n_bases, static.n_uavs):
                inbox.offer(encode(m), type(m))
    world = next(m for m in env.log.messages if isinstance(m, WorldState))  # step 10's: a BA step
    assert world.step == 10
    r = inbox.offer(encode(world), WorldState)
    assert not r.published                                  # it waits for its base's task of step 10
    r = inbox.peer_lost(base)
    assert len(r.published) == 2 and r.published[1].hotspot == env.uas[4].task  # decided, its task kept
    assert ("warn", f"uav_4: {base} lost (liveliness): not waiting for it") in r.notes
    assert any(sev == "info" and "uav_4: fallback at step 10: no task from" in text for sev, text in r.notes)
    assert inbox.peer_back(base).notes == [("info", f"uav_4: {base} is back")] and not inbox.lost
