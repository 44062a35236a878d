"""Observation sizes, slot order, padding, K-means, masks == simulator feasibility, critic input."""

import numpy as np
import pytest

from firefight.levels.config import LevelsError, load_levels
from firefight.runtime.env import LEVELS, HierarchicalEnv
from firefight.runtime.runner import random_masked, scripted
from sim_node import core as C
from sim_node.scenario import load_scenario
from simkit import run_steps as _turns
from uav_node import ua as UA


@pytest.mark.parametrize("suite, sizes", [
    ("static", {"cca": 165, "ba": 78, "ua": 29, "cca_heads": 60, "ba_heads": 14, "ua_heads": 10, "critic": 367}),
    ("scale-large", {"cca": 271, "ba": 78, "ua": 29, "cca_heads": 100, "ba_heads": 14, "ua_heads": 10, "critic": 641}),
])
def test_exact_sizes(suite, sizes):
    env = HierarchicalEnv(load_scenario(suite))
    seen = {}
    for level, turns in _turns(env, scripted(env.caps), 0, 1):
        for t in turns:
            seen[level] = (t.obs.shape[0], t.mask.shape[0])
    assert seen["cca"] == (sizes["cca"], sizes["cca_heads"])
    assert seen["ba"] == (sizes["ba"], sizes["ba_heads"])
    assert seen["ua"] == (sizes["ua"], sizes["ua_heads"])
    assert env.critic_input().shape == (sizes["critic"],)
    assert env.caps.flat_obs == 84


def test_critic_input_is_the_papers_367():
    caps = load_levels().capacities
    assert caps.critic == 165 + 60 + 3 * 14 + 10 * 10 == 367


def test_cca_slots_ordered_and_padded():
    env = HierarchicalEnv(load_scenario("static"))
    turn = next(t for lv, ts in _turns(env, scripted(env.caps), 4, 1) if lv == "cca" for t in ts)
    K, M = env.caps.hotspots, env.caps.bases
    hot = turn.obs[:4 * K].reshape(K, 4)
    valid = turn.mask.reshape(K, M).any(axis=1)
    assert valid.sum() == 8 and valid[:8].all()
    assert (hot[8:] == 0).all()  # padded slots are zero and masked
    pri, inten = hot[:8, 3], hot[:8, 2]
    for a, b in zip(range(7), range(1, 8)):  # descending priority, then descending intensity
        assert pri[a] > pri[b] or (pri[a] == pri[b] and inten[a] >= inten[b])
    members = [m for m in env.cca.slots.slot_members if m]
    assert sorted(k for m in members for k in m) == list(range(8))
    src = turn.obs[4 * K + 3 * M + 10 * (M + 3):][:15].reshape(5, 3)
    assert (src[3:] == 0).all() and (src[:3, 2] >= 0.6).all()  # 3 real sources of 5 slots


def test_ua_sources_and_neighbours_by_distance():
    env = HierarchicalEnv(load_scenario("static"))
    for level, turns in _turns(env, scripted(env.caps), 1, 40):
        if level != "ua" or env.t != 39:
            continue
        for t in turns:
            src = t.obs[11:23].reshape(3, 4)
            d = np.hypot(src[:, 0], src[:, 1])
            assert (np.diff(d) >= 0).all()
            nb = t.obs[23:29].reshape(2, 3)
            assert np.hypot(nb[0, 0], nb[0, 1]) <= np.hypot(nb[1, 0], nb[1, 1])


def test_ba_uavs_available_first_and_null_when_nothing_to_do():
    env = HierarchicalEnv(load_scenario("static"))
    nulls = 0
    for level, turns in _turns(env, scripted(env.caps), 2, 120):
        if level != "ba":
            continue
        for t in turns:
            n = env.caps.ba_uavs
            avail = t.mask[:n]
            assert not avail.any() or avail[:avail.sum()].all()  # available UAVs take the first slots
            nulls += t.null
            assert t.null == (not t.mask.any())
            if not t.null:
                assert t.mask[:n].any() and t.mask[n:].any()
    assert nulls > 0


def test_kmeans_path_with_30_hotspots():
    env = HierarchicalEnv(load_scenario("scale-large"))
    turn = next(t for lv, ts in _turns(env, scripted(env.caps), 0, 1) if lv == "cca" for t in ts)
    K, M = env.caps.hotspots, env.caps.bases
    assert turn.mask.reshape(K, M).any(axis=1).sum() == 20  # 30 active hotspots -> 20 clusters
    members = [k for m in env.cca.slots.slot_members for k in m]
    assert sorted(members) == list(range(30))  # every hotspot in exactly one cluster
    env.act("cca", {0: np.zeros(K, np.int64) + 3})
    assert (env.assigned[:30] == 3).all()


def test_masks_equal_simulator_feasibility_both_ways():
    """Over many states of random and scripted episodes: an action is masked in exactly when the
    simulator would accept the command it decodes to (every action the heads can express), but for
    the one rule beyond feasibility (docs/spaces.md): no hold at a lake, loaded, with the task
    refused for fuel, when home is open."""
    tmp = np.zeros((64, 2))
    checked = accepted = 0

    def refused(i, kind, target):
        return C.check_command(0, i, kind, target, sim.params, sim.uf, sim.ui, sim.hf, sim.hi, sim.sf, sim.ei,
                               sim.geo, tmp, sim.n_uav, sim.n_sources, sim.n_hotspots)[0]

    def hold_ruled_out(i):
        task = env.uas[i].task
        return (task >= 0 and refused(i, C.GOTO_HOTSPOT, task) == C.R_FUEL and sim.uf[0, i, C.WATER] > 0
                and sim.ui[0, i, C.AT_SOURCE] >= 0 and refused(i, C.RETURN, 0) == C.ACCEPTED)

    for suite, seed, make in (("dynamic-high", 3, random_masked), ("static", 5, scripted), ("static", 6, random_masked)):
        env = HierarchicalEnv(load_scenario(suite))
        sim = env.sim
        for level, turns in _turns(env, make(env.caps), seed, 250):
            if level != "ua":
                continue
            for t in turns:
                i = t.agent
                for macro in range(UA.N_MACRO):
                    slots = range(env.caps.ua_source_head) if macro == 0 else [0]
                    for s in slots:
                        if macro == 0 and s >= env.caps.ua_sources:
                            assert not t.mask[UA.N_MACRO + s]
                            continue
                        kind, target = UA.decode(macro, s, env.uas[i].task, env.uas[i].src_slot)
                        ok = not (kind == C.GOTO_HOTSPOT and target < 0) and refused(i, kind, target) == C.ACCEPTED
                        if kind == C.GOTO_WATER and ok and hold_ruled_out(i):
                            ok = False
                        masked_in = t.mask[UA.N_MACRO + s] if macro == 0 else t.mask[macro]
                        assert masked_in == ok, (suite, env.t, i, macro, s)
                        checked += 1
                        accepted += ok
    assert checked > 20_000 and 0.1 < accepted / checked < 0.9


def test_masked_actions_are_never_refused():
    for seed in range(3):
        env = HierarchicalEnv(load_scenario("static"))
        refused = 0
        for level, turns in _turns(env, random_masked(env.caps), seed, 600):
            if level == "ua" and env.t > 0:
                refused += int((env.sim.so[0, :, C.SO_REFUSED] != 0).sum())
        assert refused == 0


def test_view_from_messages_matches_the_simulator():
    """The agents' WorldView, rebuilt from JSON messages only, judges every command as the
    simulator does (so nodes that see only messages make the same masks)."""
    env = HierarchicalEnv(load_scenario("dynamic-medium"))
    sim = env.sim
    tmp = np.zeros((64, 2))
    for level, turns in _turns(env, scripted(env.caps), 1, 150):
        if level != "ua":
            continue
        view = env.uas[env.t % env.n_uav].view  # each agent keeps its own view
        for i in range(sim.n_uav):
            for kind in range(5):
                for target in range(sim.n_hotspots):
                    a = C.check_command(0, i, kind, target, sim.params, sim.uf, sim.ui, sim.hf, sim.hi, sim.sf,
                                        sim.ei, sim.geo, tmp, sim.n_uav, sim.n_sources, sim.n_hotspots)[0]
                    b = C.check_command(0, i, kind, target, view.params, view.uf, view.ui, view.hf, view.hi,
                                        view.sf, view.ei, view.geo, tmp, view.n_uav, view.n_sources,
                                        view.n_hotspots)[0]
                    assert a == b


def test_capacities_must_fit(tmp_path):
    levels = load_levels()
    with pytest.raises(LevelsError, match="scale-large.*5 bases, capacity `bases` is 3"):
        HierarchicalEnv(load_scenario("scale-large"), levels=levels.__class__(
            levels.intervals, levels.capacities, {}, levels.normalisation, levels.rewards))
    bad = tmp_path / "levels.yaml"
    bad.write_text(open(load_levels.__defaults__[0]).read().replace("ba_uavs: 4", "ba_uavs: four"))
    with pytest.raises(LevelsError, match="capacities.ba_uavs"):
        load_levels(bad)


def test_world_view_refuses_messages_that_do_not_fit():
    import msgspec
    from sim_node.view import ViewError, WorldView, layout_message, world_message
    from firefight_msgs_json import Outbox
    sc = load_scenario("static")
    sim = C.FireFightSim(sc, 1)
    sim.reset([1])
    out = Outbox("sim", 1)
    layout, world = layout_message(sim, 0, out), world_message(sim, 0, out)
    view = WorldView(sc)
    for change, field in ((dict(flight_mode="plannned"), "$.flight_mode"), (dict(uav_home=[5] * 10), "$.uav_home[0]")):
        with pytest.raises(ViewError, match=__import__("re").escape(field)):
            view.load(msgspec.structs.replace(layout, **change))
    view.load(layout)
    bad = [
        (dict(hotspot_id=[0, 1, 2, 3, 4, 5, 6, 6]), "$.hotspot_id[7]"),
        (dict(uav_at_source=[7] + [-1] * 9), "$.uav_at_source[0]"),
        (dict(uav_holding_slot=[-1, 10] + [-1] * 8), "$.uav_holding_slot[1]` is 10"),  # 10 slots per source: 0-9
        (dict(uav_task=[C.GOTO_HOTSPOT] + [-1] * 9, uav_target=[99] + [0] * 9), "$.uav_target[0]"),
        (dict(episode_id="static/2"), "episode"),
        (dict(uav_x=[0.0] * 9), "$.uav_x"),
    ]
    for change, text in bad:
        with pytest.raises(ViewError, match=__import__("re").escape(text)):
            view.update(msgspec.structs.replace(world, **change))
    view.update(world)  # the good message still goes through after the refusals


def test_env_refuses_masked_out_actions():
    env = HierarchicalEnv(load_scenario("static"))
    env.reset(0)
    turns = env.observe("cca")
    with pytest.raises(ValueError, match="cca: slot 0 -> base 7 is masked out"):
        env.act("cca", {0: np.full(env.caps.hotspots, 7)})
    action = np.where(turns[0].mask.reshape(env.caps.hotspots, -1).any(1), 1, -1)  # all to base 1
    env.act("cca", {0: action})
    turns = env.observe("ba")
    with pytest.raises(ValueError, match=r"ba: actions for agents \[1\], deciding now are \[0, 1, 2\]"):
        env.act("ba", {1: (3, 0)})  # one action per deciding agent
    actions = {t.agent: None if t.null else (int(np.argmax(t.mask[:4])), int(np.argmax(t.mask[4:]))) for t in turns}
    with pytest.raises(ValueError, match=r"ba_1: action \(uav slot 3, hotspot slot 0\) is masked out"):
        env.act("ba", {**actions, 1: (3, 0)})  # base 1 has 3 UAVs: slot 3 is padding
