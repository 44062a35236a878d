"""The optimiser: OR-Tools routing every minute and the per-minute assignment it was compared with.

Plans are feasible (the route's flight fits the fuel above the reserve, every leg after the first
passes a source, all drops on a hotspot go to one UAV), flown in the simulator nothing is refused
and no no-fly cell is entered, and both are deterministic for a seed, alone or in a batch.
"""

import hashlib
import math

import numpy as np
import pytest

from firefight.baselines import plan_cost as PC
from firefight.baselines.optimizer import (AssignmentPolicy, RoutingPolicy, leg, load_optimizer_config, required_drops,
                                 route_starts, solve_routing)
from sim_node import core as C
from sim_node.episode import run_episode, state_bytes
from sim_node.scenario import load_scenario


def _state_at(suite, seed, steps, policy):
    sim = C.FireFightSim(load_scenario(suite), 1, policy.flight_mode)
    sim.reset([seed])
    for _ in range(steps):
        sim.step(policy(sim))
    return sim


@pytest.mark.parametrize("suite, seed, steps", [("static", 0, 0), ("static", 3, 40), ("dynamic-high", 1, 130)])
def test_routing_plan_is_feasible(suite, seed, steps):
    cfg = load_optimizer_config("optimizer_vrp")
    sim = _state_at(suite, seed, steps, RoutingPolicy(cfg))
    inst = PC.plan_instance(sim, 0, cfg.plan_horizon_min)
    routes, objective, drop_steps, _ = solve_routing(inst, cfg)
    assert objective is not None
    starts = route_starts(inst)
    need = np.minimum(required_drops(inst), cfg.max_visits_per_hotspot)
    fpk, reserve = inst.prm[PC.M_FUEL_PER_KM], inst.prm[PC.M_RESERVE]
    served = np.zeros(len(need), np.int64)
    holds = {}  # hotspot -> (take-off, drop) intervals of the plan, the longest hold assumed
    longest = {k: max(inst.steps[s, inst.hot_point[k]] for s in np.flatnonzero(inst.is_source))
               for k in range(len(need))}
    for i, route in enumerate(routes):
        if not inst.uav_ok[i]:
            assert route == []  # a failed UAV gets no task
            continue
        point, loaded, km = starts[i].point, starts[i].loaded, 0.0
        step = starts[i].step
        for k, drop in zip(route, drop_steps[i]):
            flown, steps = leg(inst, point, k, loaded)  # direct if loaded, else via a source: the reload
            assert math.isfinite(flown)
            assert drop >= step + steps - 1  # the drop comes no sooner than the sortie allows
            km += flown
            step = drop + 1
            point, loaded = inst.hot_point[k], False
            served[k] += 1
            holds.setdefault(k, []).append((drop - longest[k], drop))
        km += inst.dist[point, inst.uav_home[i]]
        assert fpk * km <= starts[i].fuel - reserve + 1e-3, f"UAV {i}: {fpk * km:.1f} kg > {starts[i].fuel - reserve:.1f}"
    assert (served <= need).all()
    assert served.sum() == need.sum()  # the fleet can serve them all here: no drop is skipped
    for k, spans in holds.items():  # one UAV per hotspot: no two holds overlap
        spans.sort()
        assert all(b0 > a1 for (_, a1), (b0, _) in zip(spans, spans[1:])), (k, spans)


@pytest.mark.parametrize("make", [lambda: RoutingPolicy(load_optimizer_config("optimizer_vrp")),
                                  lambda: AssignmentPolicy(load_optimizer_config("optimizer_lsa"))],
                         ids=["vrp", "lsa"])
def test_optimizer_episode_flies_planned_and_refuses_nothing(make):
    sc = load_scenario("static")
    a = run_episode(sc, 1, make()).metrics
    b = run_episode(sc, 1, make()).metrics
    assert a["trajectory_sha256"] == b["trajectory_sha256"]  # deterministic for a seed
    assert a["flight_mode"] == "planned" and a["nofly_entries"] == 0
    assert a["refused_commands"] == 0, a["refused_by_reason"]
    # every hotspot out (I <= I_safe): an out hotspot may keep some intensity, so containment can be
    # below 100 (static seed 1, lsa, separation rules on: one ends at 71.4, containment 99.74 %)
    assert not a["timed_out"] and a["hotspots_active"] == 0
    assert a["min_landing_fuel_kg"] is None or a["min_landing_fuel_kg"] >= sc.uav.fuel_reserve_kg - 1e-6


def test_assignment_rounds_give_each_hotspot_one_uav_per_round():
    cfg = load_optimizer_config("optimizer_lsa")
    sim = _state_at("static", 2, 0, AssignmentPolicy(cfg))
    inst = PC.plan_instance(sim, 0, cfg.plan_horizon_min)
    tasks = AssignmentPolicy(cfg).plan(inst)
    assert all(len(t) <= 1 for t in tasks)  # one hotspot per UAV per minute
    counts = np.bincount([t[0] for t in tasks if t], minlength=sim.n_hotspots)[inst.hot_ids]
    assert (counts <= required_drops(inst)).all() and counts.sum() == min(sim.n_uav, required_drops(inst).sum())


def test_routing_batch_equals_single_runs():
    """Two dynamic-high seeds side by side for 36 steps: each environment's states are those of
    its single run (the solver sees only its own environment)."""
    sc = load_scenario("dynamic-high")
    cfg = load_optimizer_config("optimizer_vrp")

    def trail(sim, policy, b, steps):
        out = []
        for _ in range(steps):
            sim.step(policy(sim))
            out.append(hashlib.sha256(state_bytes(sim, b)).hexdigest())
        return out

    batch = C.FireFightSim(sc, 2, "planned")
    batch.reset([4, 5])
    policy = RoutingPolicy(cfg)
    both = [[], []]
    for _ in range(36):
        batch.step(policy(batch))
        for b in range(2):
            both[b].append(hashlib.sha256(state_bytes(batch, b)).hexdigest())
    for b, seed in enumerate((4, 5)):
        alone = C.FireFightSim(sc, 1, "planned")
        alone.reset([seed])
        assert trail(alone, RoutingPolicy(cfg), 0, 36) == both[b]


def _short_of_fuel(inst: PC.PlanInstance) -> PC.PlanInstance:
    """The instance with every UAV hovering over hotspot 0 with fuel for 20 km above the reserve:
    no sortie from there is affordable."""
    n = len(inst.uav_ready)
    fuel = inst.prm[PC.M_RESERVE] + 20 * inst.prm[PC.M_FUEL_PER_KM]
    return inst._replace(uav_point=np.full(n, inst.hot_point[0]), uav_fuel=np.full(n, fuel),
                   uav_water=np.zeros(n), uav_commit=np.full(n, -1), uav_ready=np.zeros(n, np.int64))


def test_a_uav_short_of_fuel_for_every_drop_is_routed_from_its_base_refuelled():
    """Static seed 35 under the optimiser once left every UAV holding where it was, its fuel too
    low for any drop and a route from there empty, while the solver searched for ever for a second
    solution. Such a UAV starts its route at its base with a full tank, after flying home."""
    cfg = load_optimizer_config("optimizer_vrp")
    sim = _state_at("static", 0, 0, RoutingPolicy(cfg))
    inst = _short_of_fuel(PC.plan_instance(sim, 0, cfg.plan_horizon_min))
    starts = route_starts(inst)
    for i, s in enumerate(starts):
        assert s.point == inst.uav_home[i] and s.fuel == inst.prm[PC.M_FUEL_CAP]
        assert s.step == inst.steps[inst.hot_point[0], inst.uav_home[i]]
    routes, objective, _, branches = solve_routing(inst, cfg)
    assert objective is not None and branches <= cfg.solver_branches
    assert sum(map(len, routes)) == np.minimum(required_drops(inst), cfg.max_visits_per_hotspot).sum()


def test_the_branch_limit_stops_a_search_and_keeps_its_best_plan():
    """solver_branches bounds the search in a count of branches, not seconds: the same plan on any
    machine, and a feasible one."""
    from dataclasses import replace
    cfg = load_optimizer_config("optimizer_vrp")
    sim = _state_at("static", 3, 40, RoutingPolicy(cfg))
    inst = PC.plan_instance(sim, 0, cfg.plan_horizon_min)
    tight = replace(cfg, solver_branches=50)
    a, b = solve_routing(inst, tight), solve_routing(inst, tight)
    assert a[3] == tight.solver_branches + 1  # stopped by the limit
    assert a[:3] == b[:3] and a[1] is not None
    assert a[1] >= solve_routing(inst, cfg)[1]  # the full budget's plan is no worse
