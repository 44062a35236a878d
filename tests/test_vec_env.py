"""The batched path (firefight/runtime/vec_env.py) against the agents that hear only messages: the same
observations and masks bit for bit, the same rewards and critic inputs, over random and scripted
episodes; plus its reward sums, seeding and automatic resets."""

import numpy as np
import pytest

from firefight.runtime.env import LEVELS, HierarchicalEnv
from firefight.runtime.runner import random_masked, scripted
from firefight.levels.config import TRAINING_SEED_BASE
from firefight.runtime.vec_env import HierarchyVecEnv
from sim_node.scenario import load_scenario


def _as_row(level, action, caps):
    if action is None:
        return np.full(caps.hotspots if level == "cca" else 2, -1, np.int64)
    return np.asarray(action, np.int64)


def _side_by_side(suite, make, seeds, steps):
    """Drive one bus env per seed with its agents' own choices, and the vector env with the same
    actions; compare everything each level produces. Returns the number of rows compared."""
    sc = load_scenario(suite)
    envs = [HierarchicalEnv(sc) for _ in seeds]
    method = make(envs[0].caps)
    for env, seed in zip(envs, seeds):
        env.use(method.policies, method.greedy)
        env.reset(seed)
    venv = HierarchyVecEnv(sc, len(seeds))
    venv.reset(seeds)
    caps = venv.caps
    compared = 0
    for _ in range(steps):
        if any(env.done for env in envs):
            break
        for b, env in enumerate(envs):
            assert np.array_equal(venv.critic_input(b), env.critic_input())
        for level in LEVELS:
            rows = venv.observe(level)
            actions = np.zeros((len(rows.env), caps.hotspots if level == "cca" else 2), np.int64)
            by_env = {}
            for b, env in enumerate(envs):
                turns = env.observe(level)
                agents = env.agents[level]
                by_env[b] = {t.agent: (t, agents[t.agent].choose(t)) for t in turns}
            assert sorted((int(e), int(a)) for e, a in zip(rows.env, rows.agent)) == sorted(
                (b, a) for b, d in by_env.items() for a in d)
            for r, (b, a) in enumerate(zip(rows.env, rows.agent)):
                turn, action = by_env[b][a]
                assert rows.obs[r].tobytes() == turn.obs.tobytes(), (level, b, a, envs[b].t)
                assert np.array_equal(rows.mask[r], turn.mask) and rows.null[r] == turn.null
                actions[r] = _as_row(level, action, caps)
                compared += 1
            venv.act(level, actions)
            for b, env in enumerate(envs):
                env.act(level, {a: act for a, (t, act) in by_env[b].items()})
        for b, env in enumerate(envs):
            assert venv.rewards["cca"][b] == env.rewards["cca"]
            assert np.array_equal(venv.rewards["ba"][b], env.rewards["ba"])
            assert np.array_equal(venv.rewards["ua"][b], env.rewards["ua"])
    return compared


@pytest.mark.change_detector  # tests/README.md: the rewrite protocol
@pytest.mark.parametrize("suite, make, steps", [
    ("static", scripted, 200), ("static", random_masked, 150), ("dynamic-high", random_masked, 150),
    ("dynamic-medium", scripted, 150), ("scale-large", scripted, 40),
])
def test_batched_path_equals_the_agents_bit_for_bit(suite, make, steps):
    assert _side_by_side(suite, make, [3, 11, 20001], steps) > 1000


def test_reward_sums_and_elapsed_steps_match_the_per_step_rewards():
    sc = load_scenario("static")
    venv = HierarchyVecEnv(sc, 2)
    venv.reset([0, 1])
    per_step = {lv: [] for lv in LEVELS}
    seen = {lv: [] for lv in LEVELS}
    gen = np.random.default_rng(0)
    for _ in range(40):
        for level in LEVELS:
            rows = venv.observe(level)
            for r in np.flatnonzero(~rows.null & ~rows.first):
                seen[level].append((int(rows.env[r]), int(rows.agent[r]), int(venv.t[rows.env[r]]),
                                    float(rows.reward[r]), int(rows.elapsed[r])))
            venv.act(level, _random_rows(level, rows, venv.caps, gen))
        for lv in LEVELS:
            per_step[lv].append(venv.rewards[lv].copy())
    for lv in LEVELS:
        assert seen[lv], lv
        for b, a, t, reward, elapsed in seen[lv]:
            assert elapsed >= 1
            expected = sum(np.atleast_1d(per_step[lv][s][b])[a] for s in range(t - elapsed, t))
            assert reward == pytest.approx(expected, abs=1e-9), (lv, b, a, t)
    cca_gaps = {e for _, _, _, _, e in seen["cca"]}
    assert 6 in cca_gaps  # the CCA's 60 s rhythm


def _random_rows(level, rows, caps, gen):
    """Uniform masked actions, vectorised per head."""
    n = len(rows.env)
    noise = gen.random(rows.mask.shape)
    z = np.where(rows.mask, noise, -1.0)
    if level == "cca":
        heads = z.reshape(n, caps.hotspots, caps.bases)
        pick = heads.argmax(axis=2)
        return np.where(rows.mask.reshape(n, caps.hotspots, caps.bases).any(axis=2), pick, -1)
    if level == "ba":
        k = caps.ba_uavs
        return np.stack([z[:, :k].argmax(1), z[:, k:].argmax(1)], axis=1)
    return np.stack([z[:, :5].argmax(1), z[:, 5:].argmax(1)], axis=1)


def test_finished_episodes_are_reported_and_reset_to_fresh_training_seeds():
    sc = load_scenario("scale-small")
    venv = HierarchyVecEnv(sc, 2, seed=7)
    venv.reset()
    assert (venv.seeds >= TRAINING_SEED_BASE).all() and venv.seeds[0] != venv.seeds[1]
    again = HierarchyVecEnv(sc, 2, seed=7)
    again.reset()
    assert np.array_equal(again.seeds, venv.seeds)  # the same SeedSequence, the same layouts
    from firefight.policies import ScriptedPolicy
    policies = {lv: ScriptedPolicy(lv, venv.caps) for lv in LEVELS}
    ends = []
    first_seeds = venv.seeds.copy()
    for _ in range(400):
        for level in LEVELS:
            rows = venv.observe(level)
            logits, _ = policies[level](rows.obs, rows.mask, None)
            venv.act(level, _greedy_rows(level, rows, logits, venv.caps))
        ends += venv.finished
        if len(ends) >= 2:
            break
    assert len(ends) >= 2
    for end in ends:
        assert end.terminated != end.truncated and end.metrics["steps"] > 0
        assert end.critic.shape == (venv.caps.critic,)
        assert venv.seeds[end.env] != end.seed and venv.seeds[end.env] >= TRAINING_SEED_BASE
    assert {e.seed for e in ends} <= set(first_seeds.tolist()) | {int(s) for s in venv.seeds}


def _greedy_rows(level, rows, logits, caps):
    n = len(rows.env)
    z = np.where(rows.mask, logits, -np.inf)
    if level == "cca":
        heads = z.reshape(n, caps.hotspots, caps.bases)
        return np.where(rows.mask.reshape(n, caps.hotspots, caps.bases).any(axis=2), heads.argmax(axis=2), -1)
    k = caps.ba_uavs if level == "ba" else 5
    return np.stack([z[:, :k].argmax(1), z[:, k:].argmax(1)], axis=1)


def test_masked_out_actions_are_refused_naming_the_row():
    venv = HierarchyVecEnv(load_scenario("static"), 2)
    venv.reset([0, 1])
    rows = venv.observe("cca")
    with pytest.raises(ValueError, match=r"cca: env 0 agent 0: action .* is masked out"):
        venv.act("cca", np.full((2, venv.caps.hotspots), 7))
    with pytest.raises(ValueError, match="expected"):
        venv.act("cca", np.zeros((3, 2)))
    assert len(rows.env) == 2
