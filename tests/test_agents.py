"""The message boundary: agents that hear only messages, the simulator host, the bus's topic map,
schedule and link cuts, restarts from the last message, the critic input and the imbalance term,
and the builders writing exactly their features; and the episodes' regression reference
(tests/data/hierarchy_sha256.json: recorded before the agents were split out, which changed no
episode, and rewritten by `bench/hierarchy_hashes.py --write` only with a change meant to change
episodes, e.g. the calibration's readings; and once on an AMD EPYC (AVX2) CI machine, 23 of the
280 having been recorded on a CPU whose BLAS kernel rounded a no-fly zone's rotation differently:
layouts no longer use BLAS, see tests/test_scenarios.py)."""

import json
from pathlib import Path

import numpy as np
import pytest

from base_node import ba as BA
from command_center_node import cca as CCA
from firefight_msgs_json import BaSummary, BaTask, CcaAssignment, UavCommand, UavStatus, WorldState
from firefight.levels.agent import ba_decides, cca_decides
from firefight.runtime.centralised import RewardModel
from firefight.levels.config import load_levels
from firefight.runtime.env import HierarchicalEnv
from firefight.runtime.runner import random_masked, run_hierarchy, scripted
from sim_node import core as C
from sim_node.host import SimulatorHost
from sim_node.injections import parse_injections
from sim_node.scenario import SUITES, load_scenario
from simkit import command, hierarchy_step, layout, run_steps, sim_on, tiny
from uav_node import ua as UA
from uav_node.agent import UavAgent

REFERENCE = Path(__file__).parent / "data" / "hierarchy_sha256.json"


@pytest.mark.change_detector  # tests/README.md: the rewrite protocol
@pytest.mark.parametrize("suite", SUITES)
def test_episodes_equal_the_regression_reference(suite):
    """Seeds 0-1 here; `python bench/hierarchy_hashes.py --check` runs seeds 0-19 of every suite."""
    ref = json.loads(REFERENCE.read_text())[suite]
    env = HierarchicalEnv(load_scenario(suite))
    for name, make in (("scripted", scripted), ("random", random_masked)):
        for seed in (0, 1):
            got = run_hierarchy(env, make(env.caps), seed).metrics["trajectory_sha256"]
            assert got == ref[name][str(seed)], (suite, name, seed)


def _messages(log, kind):
    return [m for m in log.messages if isinstance(m, kind)]


def test_messages_follow_the_topic_map_and_the_schedule():
    """At every step each level's messages go out exactly when the schedule says, each tagged with
    the step; the CCA's view of a base's availability is that base's latest summary."""
    env = HierarchicalEnv(load_scenario("dynamic-high"))
    method = random_masked(env.caps)
    latest = {}
    event_before = False
    iv = env.levels.intervals
    checked_avail = 0
    for level, turns in run_steps(env, method, 2, 300):
        t, log = env.t, env.log
        world = next(m for m in log.messages if isinstance(m, WorldState))
        event = bool(world.events)
        if level == "cca":
            assert world.step == t and log.messages.index(world) <= 1  # it opens the step (after a layout)
            if turns:
                assert cca_decides(iv, t, event)
                o_base = CCA.offsets(env.caps.hotspots, env.caps.bases, env.caps.uavs)[0]
                for j in range(env.n_bases):
                    expected = latest[j].available / latest[j].uavs if j in latest else 1.0
                    assert turns[0].obs[o_base + CCA.BASE_W * j + CCA.BASE_AVAIL] == np.float32(expected)
                    checked_avail += j in latest
            else:
                assert not cca_decides(iv, t, event)
        if level == "ua":  # the BAs have spoken: tasks and one summary per base iff they decide
            decides = ba_decides(iv, t, event, event_before)
            tasks, summaries = _messages(log, BaTask), _messages(log, BaSummary)
            assert len(summaries) == (env.n_bases if decides else 0)
            assert sorted(m.uav for m in tasks) == (list(range(env.n_uav)) if decides else [])
            assert all(m.step == t and m.sender == f"ba_{env.home[m.uav]}" for m in tasks)
            assert [(m.step, m.sender) for m in summaries] == [(t, f"ba_{m.base}") for m in summaries]
            assert len(_messages(log, CcaAssignment)) == int(cca_decides(iv, t, event))
            for m in summaries:
                latest[m.base] = m
            event_before = event
    log = env.finished_log
    commands, status = _messages(log, UavCommand), _messages(log, UavStatus)
    assert [m.uav for m in commands] == [m.uav for m in status] == list(range(env.n_uav))
    assert checked_avail > 20 and any(m.available < m.uavs for m in latest.values())


def test_a_cut_link_drops_its_messages_and_the_last_command_stays_in_force():
    sc = load_scenario("static")
    cuts = [{"link": {"action": a, "base": base, "peer": peer, "at_step": t}}
            for a, t in (("cut", 12), ("restore", 100)) for base, peer in ((1, "cca"), (0, "uav_2"))]
    env = HierarchicalEnv(sc, injections=parse_injections(cuts, sc))
    method = random_masked(env.caps)
    steps = run_steps(env, method, 4, 200)
    for level, _ in steps:  # up to step 12, before anyone has spoken
        if env.t == 12:
            break
    heard_by_1 = env.bas[1].assigned.copy()
    task_of_2 = env.uas[2].task
    changed_cca = changed_task = 0
    for _ in steps:
        if env.t >= 100:
            break
        assert np.array_equal(env.bas[1].assigned, heard_by_1)
        assert env.uas[2].task == task_of_2
        changed_cca += not np.array_equal(env.cca.assigned, heard_by_1)
        changed_task += env.bas[0].tasks[2] != task_of_2
        for msg, rx in env.log.dropped:
            assert {msg.sender, rx} in ({"cca", "ba_1"}, {"ba_0", "uav_2"})
    assert changed_cca and changed_task  # the uncut side moved on; the cut side kept the last command
    kinds = {type(m).__name__ for m, _ in env.finished_log.dropped}
    assert {"UavStatus"} <= kinds
    for _ in steps:
        if env.t % 6 == 1 and env.t > 100:
            break
    assert np.array_equal(env.bas[1].assigned, env.cca.assigned)  # new commands flow again
    assert env.uas[2].task == env.bas[0].tasks[2]


def test_a_restarted_uav_agent_resumes_from_the_last_messages():
    """A fresh UavAgent given only the layout, the current world state and the last BaTask observes
    exactly what the running one does (its task, drop count and view come back)."""
    env = HierarchicalEnv(load_scenario("static"))
    method = scripted(env.caps)
    steps = run_steps(env, method, 1, 300)
    last_task = {}
    restarted = 0
    for level, turns in steps:
        if level == "ua":
            for m in _messages(env.log, BaTask):
                last_task[m.uav] = m
            if env.t in (45, 91, 150):
                for i in range(env.n_uav):
                    fresh = UavAgent(i, env.scenario, env.levels)
                    fresh.reset(env.host.layout)
                    fresh.receive(env.host.world if env.t else env.log.messages[1])  # this step's world state
                    if i in last_task:
                        fresh.receive(last_task[i])
                    t, live = fresh.observe(), turns[i]
                    assert t.obs.tobytes() == live.obs.tobytes() and np.array_equal(t.mask, live.mask)
                    assert (fresh.task, fresh.task_drops) == (env.uas[i].task, env.uas[i].task_drops)
                    restarted += 1
    assert restarted == 30


def test_agents_refuse_messages_that_do_not_fit_and_keep_their_state():
    env = HierarchicalEnv(load_scenario("static"))
    env.use(scripted(env.caps).policies, True)
    env.reset(0)
    list(hierarchy_step(env))
    ua, ba, cca = env.uas[4], env.bas[1], env.cca
    before = (ua.task, ba.assigned.copy(), cca.base_avail.copy())
    o = env.host.outbox
    eid = env.host.layout.episode_id
    with pytest.raises(ValueError, match=r"\$\.uav` is 5, this is UAV 4"):
        ua.receive(o.make(BaTask, 1, episode_id=eid, base=1, uav=5, hotspot=0, drops_at_tasking=0))
    with pytest.raises(ValueError, match=r"\$\.hotspot` is 99"):
        ua.receive(o.make(BaTask, 1, episode_id=eid, base=1, uav=4, hotspot=99, drops_at_tasking=0))
    with pytest.raises(ValueError, match="out of range"):
        ba.receive(o.make(CcaAssignment, 1, episode_id=eid, hotspot_id=[0, 42], base=[1, 1]))
    with pytest.raises(ValueError, match=r"\$\.base` is 7"):
        cca.receive(o.make(BaSummary, 1, episode_id=eid, base=7, uavs=3, available=1, failed=0,
                           mean_fuel_ratio=0.5, unserved_hotspots=[]))
    assert (ua.task, ba.assigned.tolist(), cca.base_avail.tolist()) == (before[0], before[1].tolist(), before[2].tolist())


def test_the_host_keeps_a_missing_command_in_force_and_rejects_foreign_ones(tmp_path):
    sc = tiny(tmp_path, n_uav=2, uav={"per_base": [2]})
    lay = layout(sc, [[0, 0]], [[30, 0]], [[60, 0]], [3000.0])
    host = SimulatorHost(sc)
    host.sim.reset = lambda seeds: host.sim.load_layout(0, seeds[0], lay)
    layout_msg, world = host.reset(0)
    out = host.outbox
    eid = layout_msg.episode_id

    def cmd(step, uav, kind=C.GOTO_WATER, target=0, episode=eid):
        return out.make(UavCommand, step, episode_id=episode, uav=uav, kind=kind, target=target)

    host.step([cmd(0, 0), cmd(0, 1)])
    x1 = list(host.sim.uf[0, :, C.UX])
    host.step([cmd(1, 1, C.CONTINUE)])  # UAV 0's command is missing: it keeps flying to the lake
    assert host.missed == 1 and host.sim.uf[0, 0, C.UX] > x1[0] and host.sim.ui[0, 0, C.TASK] == C.GOTO_WATER
    host.step([cmd(1, 0, C.RETURN), cmd(2, 0, C.RETURN, episode="other/1"), cmd(2, 7), cmd(2, 1, C.RETURN),
               cmd(2, 1, C.GOTO_WATER)])
    assert host.rejected == 4 and host.missed == 2  # wrong step, episode, UAV id; a second from UAV 1
    assert host.sim.ui[0, 0, C.TASK] == C.GOTO_WATER  # its stale RETURN was not applied
    assert host.sim.so[0, 1, C.SO_REFUSED] == C.R_BUSY  # UAV 1's first command was the one applied


def test_critic_input_is_the_true_state_and_the_commands_in_force():
    env = HierarchicalEnv(load_scenario("static"))
    caps = env.caps
    for level, turns in run_steps(env, random_masked(caps), 0, 40):
        pass
    x = env.critic_input()
    assert x.shape == (caps.critic,) == (367,)
    g = caps.cca_obs
    truth = CCA.observe(env.sim, caps, env.levels.normalisation.intensity, np.ones(3), env.t / env.scenario.step_limit,
                        cluster_seed=(0, env.t))
    o_base = CCA.offsets(caps.hotspots, caps.bases, caps.uavs)[0]
    avail_cols = [o_base + CCA.BASE_W * j + CCA.BASE_AVAIL for j in range(3)]
    others = np.setdiff1d(np.arange(g), avail_cols)
    assert np.array_equal(x[others], truth.obs[others])  # the true world, not an agent's view
    tasks = env.tasks
    for j in range(3):
        mine = env.home == j
        assert x[avail_cols[j]] == np.float32(((env.sim.ui[0, mine, C.FAILED] == 0) & (tasks[mine] < 0)).mean())
    cca = x[g:g + caps.cca_heads].reshape(caps.hotspots, caps.bases)
    a = env.cca.last_action
    assert np.array_equal(cca.argmax(1)[a >= 0], a[a >= 0]) and cca[a < 0].sum() == 0
    assert cca.sum() == (a >= 0).sum()
    o = g + caps.cca_heads
    for j, agent in enumerate(env.bas):
        v = x[o + j * caps.ba_heads:o + (j + 1) * caps.ba_heads]
        if agent.last_action is None:
            assert v.sum() == 0
        else:
            u, h = agent.last_action
            assert v[u] == 1 and v[caps.ba_uavs + h] == 1 and v.sum() == 2
    o += caps.bases * caps.ba_heads
    for i, agent in enumerate(env.uas):
        v = x[o + i * caps.ua_heads:o + (i + 1) * caps.ua_heads]
        macro, src = agent.last_action if agent.last_action is not None else (None, None)
        expected = np.zeros(caps.ua_heads)
        if macro is not None:
            expected[macro] = 1
            if macro == UA.H_GOTO_WATER:
                expected[UA.N_MACRO + src] = 1
        assert np.array_equal(v, expected), i


def test_imbalance_is_the_variance_of_the_bases_workloads(tmp_path):
    """Two bases 40 km apart, three hotspots, no obstacles: workload_j = sum over its active
    hotspots of (round trip h at 500 km/h) + priority/10 * intensity/I_norm."""
    sc = tiny(tmp_path, n_uav=2, n_hot=3, uav={"per_base": [1, 1]})
    lay = layout(sc, [[0, 0], [40, 0]], [[20, 10]], [[0, 30], [40, 40], [10, 0]], [3000.0, 2100.0, 50.0],
                 priority=[8, 4, 10])
    sim = sim_on(sc, lay)
    i_norm = 4200.0
    assigned = np.array([0, 1, 1])  # hotspot 2 is out (50 <= I_safe): it counts for nothing
    w0 = 2 * 30 / 500 + 0.8 * 3000 / i_norm
    w1 = 2 * 40 / 500 + 0.4 * 2100 / i_norm
    assert CCA.imbalance(sim, assigned, i_norm) == pytest.approx(np.var([w0, w1]), rel=1e-12)
    assert CCA.imbalance(sim, np.array([-1, -1, -1]), i_norm) == 0.0
    assert CCA.imbalance(sim, np.array([0, 0, 1]), i_norm) == pytest.approx(
        np.var([w0 + 2 * np.hypot(40, 40) / 500 + 0.4 * 2100 / i_norm, 0.0]), rel=1e-12)


SENTINEL = 12345.0


def test_every_builder_writes_exactly_its_features():
    """Each observation builder, given a buffer longer than its observation, leaves the tail
    untouched, and its last feature group lands at the documented end."""
    env = HierarchicalEnv(load_scenario("static"))
    for level, turns in run_steps(env, scripted(env.caps), 0, 61):
        pass
    caps, view = env.caps, env.uas[0].view
    t_frac = env.t / env.scenario.step_limit
    side = env.scenario.map.side_km
    tmp = np.zeros((view.wp.shape[2], 2))
    checked = 0
    for i in range(env.n_uav):
        buf, mbuf = np.full(caps.ua_obs + 7, SENTINEL), np.ones(caps.ua_heads + 3, bool)
        UA.ua_features(0, i, env.uas[i].task, view.params, view.uf, view.ui, view.hf, view.hi, view.sf, view.ei,
                       view.geo, tmp, view.n_uav, view.n_sources, view.n_hotspots, side, caps.ua_sources,
                       caps.ua_neighbours, buf[:caps.ua_obs], mbuf[:caps.ua_heads], np.zeros(3, np.int64))
        assert (buf[caps.ua_obs:] == SENTINEL).all() and mbuf[caps.ua_heads:].all()
        d = np.hypot(view.uf[0, :, C.UX] - view.uf[0, i, C.UX], view.uf[0, :, C.UY] - view.uf[0, i, C.UY])
        d[i] = np.inf
        j = int(np.argsort(d, kind="stable")[1])  # the second-nearest other UAV ends the observation
        assert buf[caps.ua_obs - 1] == view.ui[0, j, C.STATUS] / C.STATUS_MAX
        assert buf[caps.ua_obs - 3] == pytest.approx((view.uf[0, j, C.UX] - view.uf[0, i, C.UX]) / side)
        checked += 1
    for j in range(env.n_bases):
        a = env.bas[j]
        buf, mbuf = np.full(caps.ba_obs + 5, SENTINEL), np.ones(caps.ba_heads + 3, bool)
        n_avail, n_pending = BA.ba_features(
            0, j, a.assigned, a.tasks, view.params, view.uf, view.ui, view.hf, view.hi, view.sf, view.sites,
            view.n_uav, view.n_sources, view.n_hotspots, side, env.levels.normalisation.intensity, t_frac,
            caps.ba_hotspots, caps.ba_uavs, caps.ba_sources, buf[:caps.ba_obs], mbuf[:caps.ba_heads],
            np.zeros(caps.ba_uavs, np.int64), np.zeros(caps.ba_hotspots, np.int64), np.zeros(caps.ba_hotspots, bool))
        assert (buf[caps.ba_obs:] == SENTINEL).all() and mbuf[caps.ba_heads:].all()
        assert list(buf[caps.ba_obs - 3:caps.ba_obs]) == [n_avail / caps.ba_uavs, n_pending / caps.ba_hotspots, t_frac]
        checked += 1
    buf = np.full(caps.cca_obs + 5, SENTINEL)
    CCA.cca_features_hotspots(0, view.hf, view.hi, env.scenario.hotspots.safe_intensity, view.sites, view.n_bases,
                              env.cca.base_avail, view.uf, view.ui, view.sf, view.n_uav, view.n_sources, side,
                              env.levels.normalisation.intensity, t_frac, caps.hotspots, caps.bases, caps.uavs,
                              caps.sources, buf[:caps.cca_obs], np.zeros(caps.hotspots, np.int64))
    assert (buf[caps.cca_obs:] == SENTINEL).all() and buf[caps.cca_obs - 1] == t_frac
    sim = env.sim
    for i in range(env.n_uav):
        buf, mbuf = np.full(caps.flat_obs + 5, SENTINEL), np.ones(UA.N_MACRO + caps.ua_source_head + caps.flat_hotspot_head + 2, bool)
        glob = np.zeros(caps.flat_sources, np.int64)
        UA.flat_features(0, i, sim.params, sim.uf, sim.ui, sim.hf, sim.hi, sim.sf, sim.ei, sim.geo, tmp, sim.n_uav,
                         sim.n_sources, sim.n_hotspots, side, env.levels.normalisation.intensity, caps.ua_sources,
                         caps.ua_neighbours, caps.ua_source_head, caps.flat_hotspots, caps.flat_sources,
                         caps.flat_hotspot_head, buf[:caps.flat_obs], mbuf[:-2], np.zeros(caps.ua_sources, np.int64),
                         np.zeros(caps.flat_hotspots, np.int64), glob)
        assert (buf[caps.flat_obs:] == SENTINEL).all() and mbuf[-2:].all()
        last = glob[sim.n_sources - 1]  # the farthest real source; the padded slots after it stay zero
        o = caps.flat_obs - 3 * caps.flat_sources + 3 * (sim.n_sources - 1)
        assert buf[o + 2] == sim.sf[0, last, 2] and (buf[o + 3:caps.flat_obs] == 0).all()
        checked += 1
    assert checked == 2 * env.n_uav + env.n_bases


def _ua_mask(sim, task, caps):
    obs, mask = np.zeros(caps.ua_obs), np.zeros(caps.ua_heads, bool)
    UA.ua_features(0, 0, task, sim.params, sim.uf, sim.ui, sim.hf, sim.hi, sim.sf, sim.ei, sim.geo,
                   np.zeros((sim.wp.shape[2], 2)), sim.n_uav, sim.n_sources, sim.n_hotspots,
                   sim.scenario.map.side_km, caps.ua_sources, caps.ua_neighbours, obs, mask,
                   np.zeros(caps.ua_sources, np.int64))
    return mask


def test_a_loaded_uav_at_a_lake_with_its_task_out_of_fuel_reach_may_not_hold_there(tmp_path):
    """The one UA mask rule beyond feasibility: goto_water (a hold, at the lake it is at) is closed
    to a UAV with water whose task the simulator refuses for fuel, so it goes home to refuel; open
    without a task, and with the fuel for the task."""
    sc = tiny(tmp_path)
    sim = sim_on(sc, layout(sc, [[0, 50]], [[10, 50]], [[90, 50]], [3000]))
    for _ in range(40):
        if sim.ui[0, 0, C.AT_SOURCE] >= 0 and sim.uf[0, 0, C.WATER] >= sc.uav.water_capacity_kg:
            break
        at_lake = sim.ui[0, 0, C.AT_SOURCE] >= 0
        sim.step(command(sim, C.SCOOP if at_lake else (C.GOTO_WATER, 0)))
    assert sim.ui[0, 0, C.AT_SOURCE] == 0 and sim.uf[0, 0, C.WATER] == sc.uav.water_capacity_kg
    caps = load_levels().capacities_for("static")
    full = _ua_mask(sim, 0, caps)
    assert full[UA.H_GOTO_HOTSPOT] and full[UA.H_GOTO_WATER]
    # enough for home (10 km) and not for the hotspot and back (80 + 90 km), at 6 kg/km
    sim.uf[0, 0, C.FUEL] = sc.uav.fuel_reserve_kg + 6.0 * 60
    low = _ua_mask(sim, 0, caps)
    assert not low[UA.H_GOTO_HOTSPOT] and low[UA.H_RETURN]
    assert not low[UA.H_GOTO_WATER] and not low[UA.N_MACRO:UA.N_MACRO + caps.ua_sources].any()
    untasked = _ua_mask(sim, -1, caps)
    assert untasked[UA.H_GOTO_WATER] and untasked[UA.H_RETURN]


def test_the_ba_idle_term_counts_its_ready_uavs_without_a_task_while_its_hotspot_burns(tmp_path):
    """idle (paper §3.5, our reading): a base's UAVs without a task and ready for one, on standby at
    base or holding at a lake with water, while a hotspot assigned to it burns."""
    sc = tiny(tmp_path, n_uav=2)
    sim = sim_on(sc, layout(sc, [[0, 50]], [[10, 50]], [[60, 50]], [3000]))
    for _ in range(40):  # UAV 1 to the lake and full; UAV 0 stays on standby at base
        if sim.uf[0, 1, C.WATER] >= sc.uav.water_capacity_kg:
            break
        sim.step(command(sim, None, C.SCOOP if sim.ui[0, 1, C.AT_SOURCE] >= 0 else (C.GOTO_WATER, 0)))
    assert sim.ui[0, 0, C.STATUS] == C.ST_STANDBY and sim.ui[0, 1, C.STATUS] == C.ST_HOLDING
    levels = load_levels()
    model, w = RewardModel(levels, sc), levels.rewards.ba
    none = np.array([-1, -1])
    start = model.start(sim, 0, none)
    sim.step(command(sim))

    def idle(assigned, tasks):
        r_cca, r_ba, _ = model.step(sim, 0, start, np.array(assigned), np.array(tasks))
        drop = start[0][0] - sim.hf[0, 0, C.INTENSITY]
        local = (r_ba[0] - w.alpha * r_cca) / (1 - w.alpha)
        return (w.w_comp * drop / w.comp_scale - local) / w.w_idle

    assert idle([0], [-1, -1]) == pytest.approx(2)
    assert idle([0], [-1, 0]) == pytest.approx(1)   # a tasked UAV is not idle
    assert idle([-1], [-1, -1]) == pytest.approx(0)  # nothing of the base's burns
