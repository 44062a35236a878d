"""The sim-level baselines in a batch: every environment runs the episode it runs alone.

A policy keeps whatever it remembers (assignments, grid routes, chosen sources) per environment, so
a batch of B seeds gives, step for step, the bit-identical states of B single runs; and a finished
environment reset to a new seed mid-batch starts that seed's episode afresh.
"""

import hashlib

import numpy as np
import pytest

from firefight.baselines.astar_greedy import AStarGreedyPolicy
from firefight.baselines.ga import GAPolicy, load_ga_config
from firefight.baselines.greedy import GreedyPolicy
from firefight.baselines.optimizer import AssignmentPolicy, load_optimizer_config
from firefight.baselines.reference import ReferencePolicy
from sim_node import core as C
from sim_node.episode import run_episode, state_bytes
from sim_node.scenario import load_scenario

class ReducedGA(GAPolicy):
    name = "ga_reduced"

    def __init__(self):
        super().__init__(load_ga_config("ga_reduced"))


class AssignmentOptimizer(AssignmentPolicy):
    name = "optimizer_lsa"

    def __init__(self):
        super().__init__(load_optimizer_config("optimizer_lsa"))


# the routing optimiser's batch test is in test_optimizer.py (its solves are too slow for 150 steps x 8)
POLICIES = [ReferencePolicy, GreedyPolicy, AStarGreedyPolicy, ReducedGA, AssignmentOptimizer]
SEEDS = [0, 1, 2, 3]
MAX_STEPS = 150  # A*+Greedy's shared-route bug showed by step 40 on these seeds


def _digest(sim, b):
    return hashlib.sha256(state_bytes(sim, b)).hexdigest()


def _trails(sim, policy, max_steps):
    """Per environment: the state hash after reset and after every step it was live (<= max_steps)."""
    trails = [[_digest(sim, b)] for b in range(sim.batch_size)]
    for _ in range(max_steps):
        if sim.done.all():
            break
        live = np.flatnonzero(~sim.done)
        sim.step(policy(sim))
        for b in live:
            trails[b].append(_digest(sim, b))
    return trails


def _single(sc, make_policy, seed, max_steps):
    policy = make_policy()
    sim = C.FireFightSim(sc, 1, policy.flight_mode)
    sim.reset([seed])
    return _trails(sim, policy, max_steps)[0]


def _first_difference(a, b):
    return next((t for t, (x, y) in enumerate(zip(a, b)) if x != y), None if len(a) == len(b) else min(len(a), len(b)))


@pytest.mark.parametrize("suite", ["static", "dynamic-high"])
@pytest.mark.parametrize("make_policy", POLICIES, ids=lambda p: p.name)
def test_batch_of_four_seeds_equals_four_single_runs(suite, make_policy):
    sc = load_scenario(suite)
    policy = make_policy()
    batch = C.FireFightSim(sc, len(SEEDS), policy.flight_mode)
    batch.reset(SEEDS)
    trails = _trails(batch, policy, MAX_STEPS)
    assert len({t[-1] for t in trails}) == len(SEEDS)  # four different episodes
    assert batch.ei[:, C.DROPS].sum() > 0  # the UAVs did act within the cap
    for b, seed in enumerate(SEEDS):
        alone = _single(sc, make_policy, seed, MAX_STEPS)
        assert len(alone) == len(trails[b])
        assert alone == trails[b], (f"{make_policy.name} {suite} seed {seed}: batch and single run "
                                    f"differ from step {_first_difference(alone, trails[b])}")


@pytest.mark.parametrize("make_policy", POLICIES, ids=lambda p: p.name)
def test_environment_reset_mid_batch_starts_its_new_episode_afresh(make_policy):
    """scale-small episodes end in ~45-90 steps: env 0 (seed 5, the shortest for every policy)
    finishes first and is reset to seed 0 while env 1 (seed 2, the longest) is still running; its
    second episode is seed 0's single run."""
    sc = load_scenario("scale-small")
    policy = make_policy()
    sim = C.FireFightSim(sc, 2, policy.flight_mode)
    sim.reset([5, 2])
    first = [[_digest(sim, 0)], [_digest(sim, 1)]]
    while not sim.done[0]:
        assert not sim.done[1] and sim.t[0] < 400
        sim.step(policy(sim))
        first[0].append(_digest(sim, 0))
        first[1].append(_digest(sim, 1))
    assert not sim.done[1]  # env 1 is mid-episode when env 0 starts again
    sim.reset([0], env_ids=[0])
    second = [_digest(sim, 0)]
    while not sim.done.all():
        live = ~sim.done
        sim.step(policy(sim))
        if live[0]:
            second.append(_digest(sim, 0))
        if live[1]:
            first[1].append(_digest(sim, 1))
        assert sim.t.max() < 400
    for trail, seed in ((first[0], 5), (first[1], 2), (second, 0)):
        alone = _single(sc, make_policy, seed, 400)
        assert alone == trail, f"{make_policy.name} seed {seed}: differs from step {_first_difference(alone, trail)}"


def test_astar_greedy_full_episode_on_scale_small():
    """Seed 0 of scale-small has six no-fly polygons between the sites: direct-flying Greedy enters
    them; A*+Greedy flies planned and puts out every hotspot without a refused command."""
    sc = load_scenario("scale-small")
    r = run_episode(sc, 0, AStarGreedyPolicy())
    m, sim = r.metrics, r.sim
    assert not m["timed_out"] and m["steps"] < sc.time.step_limit_min * 60 / sc.time.dt_s
    present = sim.hi[0, :, C.PRESENT] != 0
    assert m["hotspots_total"] == present.sum() == 5
    assert m["hotspots_active"] == 0
    assert (sim.hf[0, present, C.INTENSITY] <= sc.hotspots.safe_intensity).all()  # every one contained
    assert (sim.hi[0, present, C.FIRST_DROP] >= 0).all()  # each by a drop, not left to burn out
    assert m["drops"] == m["effective_drops"] >= m["hotspots_total"]
    assert m["refused_commands"] == 0
    assert m["flight_mode"] == "planned" and m["nofly_entries"] == 0
    assert len(sim.layouts[0].polygons) == 6
    direct = run_episode(sc, 0, GreedyPolicy()).metrics
    assert direct["flight_mode"] == "direct" and direct["nofly_entries"] > 0  # the zones are in the way
    assert (sim.uf[0, :, C.FUEL] >= sim.params[C.P_RESERVE]).all()
