"""Flat MAPPO's PettingZoo environment (`firefight/runtime/flat_env.py`): seeding, the Discrete action's
mapping onto the simulator's commands, the action mask against the simulator, and the rewards
re-derived from the simulator state alone."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from firefight.levels.config import TRAINING_SEED_BASE
from firefight.runtime.flat_env import FlatUavEnv
from sim_node import core as C
from sim_node.layout import sample_layout

from simkit import layout, tiny

INT64_MAX = np.iinfo(np.int64).max


def _seeds(env, n):
    out = []
    for _ in range(n):
        env.reset()
        out.append(env.seed_)
        assert int(env.sim.ei[0, C.SEED]) == env.seed_  # the simulator really plays that layout
    return out


def _random_episode(env, seed, rng_seed, max_steps=None):
    """Masked uniformly random actions; yields (obs before, actions, step's returns) per step.
    An agent with nothing selectable (failed, or flying to a hotspot outside the head) is left out
    of the actions, i.e. it continues."""
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(rng_seed)
    n = 0
    while env.agents and (max_steps is None or n < max_steps):
        acts = {}
        for a in env.agents:
            ok = np.flatnonzero(obs[a]["action_mask"])
            if ok.size:
                acts[a] = int(rng.choice(ok))
        out = yield obs, acts
        obs = out[0]
        n += 1


# ------------------------------------------------------------------------------------ seeding

def test_workers_from_spawned_seed_sequences_play_different_training_seeds():
    a, b = (FlatUavEnv("static", seed=s) for s in np.random.SeedSequence(0).spawn(2))
    sa, sb = _seeds(a, 4), _seeds(b, 4)
    assert not set(sa) & set(sb)
    assert len(set(sa)) == 4  # and no worker repeats itself
    assert a.sim.hf[0, :, C.HX].tolist() != b.sim.hf[0, :, C.HX].tolist()  # different layouts


def test_fresh_instances_without_a_seed_differ():
    # the old behaviour: every fresh instance started at 10^9, so parallel workers replayed each other
    assert _seeds(FlatUavEnv("static"), 2) != _seeds(FlatUavEnv("static"), 2)


def test_the_same_seed_sequence_reproduces_the_same_episodes():
    first = _seeds(FlatUavEnv("static", seed=np.random.SeedSequence(0).spawn(2)[1]), 3)
    again_env = FlatUavEnv("static", seed=np.random.SeedSequence(0).spawn(2)[1])
    assert _seeds(again_env, 3) == first
    assert _seeds(FlatUavEnv("static", seed=42), 3) == _seeds(FlatUavEnv("static", seed=42), 3)
    assert _seeds(FlatUavEnv("static", seed=42), 3) != _seeds(FlatUavEnv("static", seed=43), 3)
    # the same layout seed gives the same observations
    x, y = FlatUavEnv("static", seed=7), FlatUavEnv("static", seed=7)
    ox, _ = x.reset()
    oy, _ = y.reset()
    for agent in x.possible_agents:
        np.testing.assert_array_equal(ox[agent]["observation"], oy[agent]["observation"])


def test_unseeded_resets_draw_training_seeds_only():
    env = FlatUavEnv("static", seed=np.random.SeedSequence(123))
    seeds = _seeds(env, 50)
    assert all(TRAINING_SEED_BASE <= s <= INT64_MAX for s in seeds)
    assert len(set(seeds)) == 50
    # never an evaluation (0..N-1) or validation (10000-10099) seed, even right after one
    env.reset(seed=10_000)
    assert all(s >= TRAINING_SEED_BASE for s in _seeds(env, 5))


def test_an_explicit_seed_is_the_layout_and_reseeds_the_stream():
    env = FlatUavEnv("static", seed=1)
    obs, _ = env.reset(seed=3)
    assert env.seed_ == 3 and int(env.sim.ei[0, C.SEED]) == 3
    lay = sample_layout(env.scenario, 3)  # exactly the layout of seed 3, as before
    np.testing.assert_array_equal(env.sim.hf[0, :env.sim.n_scheduled, C.HX], lay.hotspots[:, 0])  # then those kept for injected fires
    np.testing.assert_array_equal(env.sim.sf[0, :, :2], lay.sources)
    other = FlatUavEnv("static", seed=999)
    obs2, _ = other.reset(seed=3)
    for agent in env.possible_agents:
        np.testing.assert_array_equal(obs[agent]["observation"], obs2[agent]["observation"])
    # Gymnasium convention: reset(seed=S) reseeds the later unseeded resets from S
    assert _seeds(env, 3) == _seeds(other, 3)
    env.reset(seed=4)
    assert _seeds(env, 3) != _seeds(other, 3)


# ------------------------------------------------------------------------------ action mapping

def test_joint_and_split_action_are_inverse():
    env = FlatUavEnv("static")
    ns, nh = env.n_src_head, env.n_hot_head
    assert env.n_actions == ns + 1 + nh + 2 == 13
    pairs = [(0, s) for s in range(ns)] + [(1, 0)] + [(2, h) for h in range(nh)] + [(3, 0), (4, 0)]
    joints = [env.joint_action(m, s) for m, s in pairs]
    assert sorted(joints) == list(range(env.n_actions))  # a bijection onto Discrete(13)
    for pair, a in zip(pairs, joints):
        assert env.split_action(a) == pair
    for a in range(env.n_actions):
        assert env.joint_action(*env.split_action(a)) == a
    # the documented layout: 0-4 goto_water s, 5 scoop, 6-10 goto_hotspot h, 11 drop, 12 return
    assert [env.split_action(a)[0] for a in range(13)] == [0] * 5 + [1] + [2] * 5 + [3, 4]


def test_each_action_decodes_to_the_command_of_its_slot():
    env = FlatUavEnv("static")
    env.reset(seed=0)
    n, ns, nh = env.sim.n_uav, env.n_src_head, env.n_hot_head
    rng = np.random.default_rng(0)
    # slot tables unlike the identity, with padding, so that a slot read as an id shows
    env.src_slot = np.stack([rng.permutation(np.array([4, 2, 0, -1, -1]))[:env.src_slot.shape[1]]
                             for _ in range(n)])
    env.hot_slot = np.stack([rng.permutation(np.r_[np.arange(17, 10, -1), [-1, -1, -1]])
                             for _ in range(n)])
    for i in range(n):
        for s in range(ns):
            assert env._command(i, s) == (C.GOTO_WATER, env.src_slot[i, s])
        assert env._command(i, ns) == (C.SCOOP, 0)
        for h in range(nh):
            assert env._command(i, ns + 1 + h) == (C.GOTO_HOTSPOT, env.hot_slot[i, h])
        assert env._command(i, ns + 1 + nh) == (C.DROP, 0)
        assert env._command(i, ns + 2 + nh) == (C.RETURN, 0)
    # and the env's real slots after a reset: source ids and active hotspot ids, nearest first
    env.reset(seed=0)
    sim = env.sim
    for i in range(n):
        x, y = sim.uf[0, i, C.UX], sim.uf[0, i, C.UY]
        d = np.hypot(sim.sf[0, :, 0] - x, sim.sf[0, :, 1] - y)
        assert env.src_slot[i, :sim.n_sources].tolist() == np.argsort(d, kind="stable").tolist()
        assert [env._command(i, s)[1] for s in range(sim.n_sources)] == env.src_slot[i, :sim.n_sources].tolist()
        hots = [env._command(i, ns + 1 + h)[1] for h in range(nh)]
        assert all(k == -1 or (sim.hi[0, k, C.PRESENT] and sim.hf[0, k, C.INTENSITY] > 100) for k in hots)


# -------------------------------------------------------------------------- mask == simulator

@pytest.mark.parametrize("suite", ["static", "dynamic-high"])
def test_action_mask_is_exactly_what_the_simulator_accepts(suite):
    env = FlatUavEnv(suite)
    sim = env.sim
    tmp = np.zeros((sim.wp.shape[2], 2))
    checks = stepped = 0
    accepted_kinds, reasons = set(), set()
    episode = _random_episode(env, seed=1, rng_seed=2)
    obs, acts = next(episode)
    t = 0
    while True:
        if t % 15 == 0:
            for i, agent in enumerate(env.possible_agents):
                mask = obs[agent]["action_mask"]
                for a in range(env.n_actions):
                    kind, target = env._command(i, a)
                    reason = C.check_command(0, i, kind, target, sim.params, sim.uf, sim.ui, sim.hf,
                                             sim.hi, sim.sf, sim.ei, sim.geo, tmp, sim.n_uav,
                                             sim.n_sources, sim.n_hotspots)[0]
                    assert bool(mask[a]) == (reason == C.ACCEPTED), (t, agent, a, C.REFUSAL_NAMES[reason])
                    checks += 1
                    reasons.add(C.REFUSAL_NAMES[reason])
                    if reason == C.ACCEPTED:
                        accepted_kinds.add(kind)
                    if t % 150 == 0:  # and by running the step itself on a copy
                        twin = copy.deepcopy(sim)
                        cmd = twin.idle_commands()
                        cmd[0, i] = kind, target
                        twin.step(cmd)
                        assert bool(mask[a]) == (twin.so[0, i, C.SO_REFUSED] == C.ACCEPTED)
                        stepped += 1
        try:
            obs, acts = episode.send(env.step(acts))
        except StopIteration:
            break
        t += 1
    assert checks >= 500 and stepped >= 300
    assert accepted_kinds == {C.GOTO_WATER, C.SCOOP, C.GOTO_HOTSPOT, C.DROP, C.RETURN}
    assert {"busy", "not_at_source", "not_at_hotspot", "bad_target"} <= reasons
    if suite == "dynamic-high":
        assert {"uav_failed", "uav_repairing"} & reasons


# ------------------------------------------------------------------------------------ rewards

def _snapshot(sim):
    return {
        "xy": sim.uf[0, :, [C.UX, C.UY]].T.copy(),
        "water": sim.uf[0, :, C.WATER].copy(),
        "fuel_used": sim.uf[0, :, C.UAV_FUEL_USED].copy(),
        "task": sim.ui[0, :, C.TASK].copy(),
        "target": sim.ui[0, :, C.TARGET].copy(),
        "at_base": sim.ui[0, :, C.AT_BASE].copy(),
        "fuel_armed": sim.ui[0, :, C.FUEL_ARMED].copy(),
        "intensity": sim.hf[0, :, C.INTENSITY].copy(),
    }


def _expected_rewards(env, pre, sim, tally):
    """Paper §3.5's UA reward of every UAV, from the simulator state before and after the step."""
    cfg, sc = env.levels.rewards.ua, env.scenario
    safe, eta = sc.hotspots.safe_intensity, sc.fire.drop_effectiveness
    cap_w, cap_f = sc.uav.water_capacity_kg, sc.uav.fuel_capacity_kg
    live = pre["intensity"].copy()  # drops land in UAV order within a step
    out = []
    for i in range(sim.n_uav):
        r = 0.0
        k = sim.so[0, i, C.SO_DROP_HOT]
        if k >= 0:
            assert pre["water"][i] > 0 and sim.uf[0, i, C.WATER] == 0
            if live[k] > safe:
                r += cfg.drop
                tally["drops"] += 1
            live[k] = max(0.0, live[k] - eta * pre["water"][i])
        if pre["water"][i] < cap_w <= sim.uf[0, i, C.WATER]:  # the tank filled up: a scoop completed
            r += cfg.scoop
            tally["scoops"] += 1
        if not pre["at_base"][i] or not sim.ui[0, i, C.AT_BASE]:  # off the ground at some point
            burnt = sim.uf[0, i, C.UAV_FUEL_USED] - pre["fuel_used"][i]
            r -= cfg.fuel_per_kg * burnt + cfg.time_per_s * sc.time.dt_s
            tally["airborne"] += 1
        low = pre["fuel_armed"][i] and sim.uf[0, i, C.FUEL] / cap_f < sc.events.low_fuel_ratio
        if sim.so[0, i, C.SO_NOFLY] > 0:
            r += cfg.nofly
            tally["nofly"] += 1
        elif low:
            r += cfg.low_fuel
            tally["low_fuel"] += 1
        k = pre["target"][i]
        if pre["task"][i] == C.GOTO_HOTSPOT and sim.ui[0, i, C.TASK] == C.GOTO_HOTSPOT \
                and sim.ui[0, i, C.TARGET] == k:
            h = sim.hf[0, k, [C.HX, C.HY]]
            closed = np.hypot(*(h - pre["xy"][i])) - np.hypot(*(h - sim.uf[0, i, [C.UX, C.UY]]))
            r += cfg.progress_per_km * closed
            if closed != 0:
                tally["progress"] += 1
        out.append(r * cfg.scale)
    return out


@pytest.mark.parametrize("suite,flight,seed", [("static", "planned", 0), ("dynamic-high", "planned", 1),
                                               ("static", "direct", 2)])
def test_rewards_match_the_paper_reward_derived_from_the_simulator(suite, flight, seed):
    env = FlatUavEnv(suite)
    if flight == "direct":  # straight flight crosses no-fly zones: exercises the -1000
        env.sim = C.FireFightSim(env.scenario, 1, "direct")
    sim = env.sim
    tally = dict.fromkeys(("drops", "scoops", "airborne", "nofly", "low_fuel", "progress", "steps"), 0)
    episode = _random_episode(env, seed=seed, rng_seed=seed + 10)
    obs, acts = next(episode)
    while True:
        pre = _snapshot(sim)
        out = env.step(acts)
        rewards = out[1]
        want = _expected_rewards(env, pre, sim, tally)
        assert set(rewards) == set(env.possible_agents)
        for i, agent in enumerate(env.possible_agents):
            assert rewards[agent] == pytest.approx(want[i], rel=1e-9, abs=1e-12), (tally["steps"], agent)
        tally["steps"] += 1
        try:
            obs, acts = episode.send(out)
        except StopIteration:
            break
    assert tally["steps"] >= 500
    assert tally["drops"] >= 5 and tally["scoops"] >= 5 and tally["progress"] >= 100, tally
    assert tally["airborne"] >= 1000 and tally["low_fuel"] >= 1, tally
    if flight == "direct":
        assert tally["nofly"] >= 1, tally


def test_a_drop_on_a_hotspot_already_put_out_this_step_earns_nothing(tmp_path):
    """Two UAVs on one hotspot (max_uavs_per_hotspot relaxed to 2) drop in the same step; the
    first puts it out, so the second drop is on an inactive hotspot (not an effective drop)."""
    sc = tiny(tmp_path, n_uav=2, n_src=1, n_hot=1, hotspots={"max_uavs_per_hotspot": 2})
    lay = layout(sc, bases=[[10, 10]], sources=[[14, 10]], hotspots=[[18, 10]], intensity=[500])
    env = FlatUavEnv(scenario=sc)
    env.sim.reset = lambda seeds, env_ids=None: env.sim.load_layout(0, seeds[0], lay)
    env.reset(seed=0)
    sim, ns = env.sim, env.n_src_head
    both = lambda a: {agent: a for agent in env.agents}  # noqa: E731

    def run_until(action, done_when):
        for _ in range(20):
            out = env.step(both(action))
            if done_when():
                return out
        raise AssertionError("did not get there")

    run_until(0, lambda: (sim.ui[0, :, C.AT_SOURCE] == 0).all())           # goto_water slot 0
    run_until(ns, lambda: (sim.uf[0, :, C.WATER] >= 3000).all())            # scoop
    run_until(ns + 1, lambda: (sim.ui[0, :, C.AT_HOT] == 0).all())          # goto_hotspot slot 0
    _, rewards, *_ = env.step(both(ns + 1 + env.n_hot_head))                # drop, both at once
    assert sim.so[0, :, C.SO_DROP_HOT].tolist() == [0, 0]
    assert sim.ei[0, C.EFFECTIVE] == 1  # the simulator counts one effective drop
    cfg = env.levels.rewards.ua
    airborne = -(cfg.time_per_s * sc.time.dt_s) * cfg.scale
    assert rewards["uav_0"] == pytest.approx(cfg.drop * cfg.scale + airborne)
    assert rewards["uav_1"] == pytest.approx(airborne)


@pytest.mark.change_detector  # tests/README.md: the rewrite protocol
def test_the_batched_path_plays_each_environment_as_the_pettingzoo_view():
    """FlatVecEnv (the trainer's) with two environments equals two FlatUavEnv episodes on the same
    seeds and the same masked random actions: observations, masks and rewards at every step."""
    from firefight.runtime.flat_env import FlatVecEnv
    from sim_node.scenario import load_scenario

    sc = load_scenario("scale-small")
    seeds = (3, 4)
    venv = FlatVecEnv(sc, 2, seed=0)
    venv.reset(list(seeds))
    views = [FlatUavEnv(scenario=sc) for _ in seeds]
    obs = [v.reset(seed=s)[0] for v, s in zip(views, seeds)]
    rng = np.random.default_rng(0)
    n = sc.n_uavs
    for step in range(120):
        rows = venv.observe("flat")
        actions = np.full((len(rows.env), 1), -1, np.int64)
        want = []
        for b, view in enumerate(views):
            acts = {}
            for i, agent in enumerate(view.possible_agents):
                r = b * n + i
                assert np.array_equal(rows.obs[r], obs[b][agent]["observation"]), (step, b, i)
                assert np.array_equal(rows.mask[r], obs[b][agent]["action_mask"].astype(bool)), (step, b, i)
                if rows.mask[r].any():
                    acts[agent] = actions[r, 0] = rng.choice(np.flatnonzero(rows.mask[r]))
            obs[b], rewards, *_ = view.step(acts)
            want.append([rewards[a] for a in view.possible_agents])
        venv.act("flat", actions)
        assert venv.rewards["flat"].tolist() == want, step
    assert not venv.finished and (venv.t == 120).all()
