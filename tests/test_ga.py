"""The GA (paper §5.3) and its plan-cost model.

The model is tested against the simulator: exactly with spread off on a hand-built case that
exercises every rule of a sortie (with the separation rules, staggered take-offs and holding slots,
on and off), and with spread on within 15 % median relative error per J
component on plans from the GA's final populations. The GA beats random search at equal
evaluations, its plans respect the simulator's constraints, and it is deterministic. CI uses the
reduced-generation config `ga_reduced` where the full GA is not what is under test.
"""

import numpy as np
import pytest

from firefight.baselines import plan_cost as PC
from firefight.baselines.ga import (GAPolicy, final_population_errors, ga_state, load_ga_config, random_population,
                          run_ga, tasks_of)
from sim_node import core as C
from sim_node.episode import run_episode
from sim_node.metrics import episode_metrics
from sim_node.scenario import load_scenario
from simkit import layout, sim_on, tiny

L5 = 5  # genes per UAV in the hand-built plans

MACRO = {C.GOTO_WATER: "water", C.SCOOP: "scoop", C.GOTO_HOTSPOT: "hotspot", C.DROP: "drop", C.RETURN: "return"}


RULES_OFF = {"takeoffs_per_base_per_step": 0, "slot_spacing_km": 0.0}  # no staggering, no holding slots
RULES = {"rules on": {}, "rules off": RULES_OFF}


def _hand_built(tmp_path, i_far=2600.0, safety=RULES_OFF):
    """One base at (0, 0), sources A (10, 0) and B (0, 25); H0 (30, 0) needs two drops (3000),
    H1 (12, 18) and H3 (25, 8) one each; H2 (90, 0) is beyond any sortie from base with the 1200 kg
    tank (the sortie may spend 900 kg = 150 km; base -> H2 -> base alone is 180 km). Spread off."""
    sc = tiny(tmp_path, n_uav=2, n_src=2, n_hot=4, uav={"fuel_capacity_kg": 1200}, safety=dict(safety))
    lay = layout(sc, [[0, 0]], [[10, 0], [0, 25]], [[30, 0], [12, 18], [90, 0], [25, 8]],
                 [3000.0, 2000.0, i_far, 2400.0])
    return sc, sim_on(sc, lay, flight_mode="direct")


# UAV 0: H0, H0, H2, H3; UAV 1: H0, H1, H3 (genes are 1-based indices of the active hotspots)
HAND_PLAN = np.array([[1, 1, 3, 4, 0], [1, 2, 4, 0, 0]])


def _tasks(inst, genes):
    return tasks_of(genes, inst.hot_ids)


def test_model_plays_every_rule_of_a_sortie_on_the_hand_built_case(tmp_path):
    """The sortie rules alone (separation rules off: both UAVs take off at once to one point)."""
    sc, sim = _hand_built(tmp_path)
    inst = PC.plan_instance(sim, 0, horizon_min=120)
    _, log = PC.plan_schedule(inst, HAND_PLAN, L5)
    events = [(int(r[PC.LOG_STEP]), int(r[PC.LOG_UAV]), MACRO[int(r[PC.LOG_KIND])], int(r[PC.LOG_TARGET]))
              for r in log]
    h0, h1, h3 = inst.hot_point[0], inst.hot_point[1], inst.hot_point[3]
    home = inst.uav_home[0]
    # both fly to source A (10 km: 8 steps) and scoop (2 steps); UAV 0 takes H0 (20 km, 15 steps)
    assert events[:5] == [(0, 0, "water", events[0][3]), (0, 1, "water", events[0][3]),
                          (8, 0, "scoop", events[0][3]), (8, 1, "scoop", events[0][3]), (10, 0, "hotspot", h0)]
    # UAV 1 waits loaded at the lake while UAV 0 holds H0 (take-off at 10 to the drop at 25), and
    # takes off the step after the drop
    assert (25, 0, "drop", h0) in events and (26, 1, "hotspot", h0) in events
    # UAV 1's drop (600 left -> 0) puts H0 out, so UAV 0's second H0 task is skipped; loaded again,
    # UAV 0 cannot afford A -> H0's successor H2 and home, so it refuels first with its water aboard,
    # then finds H2 beyond any sortie from base (dropped) and flies H3
    u0 = [e for e in events if e[1] == 0]
    assert [e[2] for e in u0] == ["water", "scoop", "hotspot", "drop", "water", "scoop", "return", "hotspot", "drop"]
    assert u0[6][3] == home and u0[7][3] == h3
    # UAV 1 then serves H1; H3 is out by then, so its last task is skipped
    u1 = [e for e in events if e[1] == 1]
    assert [e[2] for e in u1] == ["water", "scoop", "hotspot", "drop", "water", "scoop", "hotspot", "drop"]
    assert u1[6][3] == h1


def test_model_staggers_take_offs_and_takes_holding_slots_as_the_simulator_does(tmp_path):
    """Separation rules on (one take-off per base per step, source slots 1.1 km apart): the two
    slots of A lie on a ring of radius 0.55 km, at (10.55, 0) and (9.45, 0). UAV 0 decides first,
    takes the nearer slot (9.45 km: 7 steps) and leaves at once; UAV 1 is sent in the same step,
    takes the other (10.55 km: 8 steps) and leaves one step later. Each scoops at its own slot, UAV
    0 flies on from 9.45 km, and every fuel check adds the ring's diameter (1.1 km)."""
    sc, sim = _hand_built(tmp_path, safety={})
    inst = PC.plan_instance(sim, 0, horizon_min=120)
    _, log = PC.plan_schedule(inst, HAND_PLAN, L5)
    rows = [(int(r[PC.LOG_STEP]), int(r[PC.LOG_UAV]), MACRO[int(r[PC.LOG_KIND])], int(r[PC.LOG_END])) for r in log]
    assert rows[:5] == [(0, 0, "water", 7), (0, 1, "water", 1 + 8), (7, 0, "scoop", 9), (9, 0, "hotspot", 9 + 15),
                        (9, 1, "scoop", 11)]
    near, far = int(log[0, PC.LOG_TARGET]), int(log[1, PC.LOG_TARGET])
    assert inst.xy[near] == pytest.approx([9.45, 0.0]) and inst.xy[far] == pytest.approx([10.55, 0.0])
    assert inst.prm[PC.M_SRC_RING2] == pytest.approx(1.1)
    # fuel after UAV 0's first sortie leg: 9.45 km, then from its slot 20.55 km to H0
    assert log[3, PC.LOG_FUEL_AFTER] == pytest.approx(1200 - 6 * (9.45 + 20.55))


@pytest.mark.parametrize("rules", list(RULES), ids=list(RULES))
@pytest.mark.parametrize("start_step", [0, 1, 30, 47])  # at 1 (rules on) UAV 1 waits to take off
@pytest.mark.parametrize("i_far", [2600.0, 50.0], ids=["H2 unreachable", "H2 out"])
def test_model_equals_simulator_with_spread_off(tmp_path, start_step, i_far, rules):
    """From a fresh start and from mid-sortie states (flights under way, a UAV holding H0, a scoop
    running, a UAV waiting to take off), the model's time, fire and fuel over the horizon are the
    simulator's to rounding, with the separation rules on and off. With H2 unreachable the plan
    never finishes (time = the horizon); with H2 out it does."""
    sc, sim = _hand_built(tmp_path, i_far, RULES[rules])
    inst0 = PC.plan_instance(sim, 0, horizon_min=120)
    plan0 = HAND_PLAN if i_far > 100 else np.where(HAND_PLAN == 4, 3, np.where(HAND_PLAN == 3, 0, HAND_PLAN))
    executor = PC.PlanExecutor()
    executor.set_plan(0, _tasks(inst0, plan0))
    cmd = sim.idle_commands()
    for _ in range(start_step):  # fly the plan this far, then plan again from where things stand
        cmd[0] = executor.commands(sim, 0)
        sim.step(cmd)
    inst = PC.plan_instance(sim, 0, horizon_min=120)
    genes = np.zeros((2, L5), np.int64)  # the tasks the executor has left, as genes of the new instance
    for i, row in enumerate(executor.tasks[0]):
        kept = [int(np.flatnonzero(inst.hot_ids == h)[0]) + 1 for h in row if h in inst.hot_ids]
        genes[i, :len(kept)] = kept
    model = PC.plan_costs(inst, genes[None], L5)[0]
    flown = PC.fly_plan(sim, 0, _tasks(inst, genes), horizon_min=120)
    assert model == pytest.approx(flown, rel=1e-12, abs=1e-12)
    assert sim.refusals[0, 1:].sum() == 0
    finished = i_far < 100
    assert (model[PC.R_TIME_MIN] < 120) == finished


@pytest.mark.parametrize("rules", list(RULES), ids=list(RULES))
def test_model_equals_simulator_on_generated_layouts_with_spread_off(tmp_path, rules):
    """Static layouts with spread off, GA plans (reduced config) from step 0 and from mid-episode,
    with the separation rules on (the suites' setting) and off."""
    from simkit import scenario
    sc = scenario(tmp_path, fire={"spread": False}, safety=dict(RULES[rules]))
    cfg = load_ga_config("ga_reduced")
    for seed, at in ((3, 0), (4, 25)):
        sim = C.FireFightSim(sc, 1, "direct")
        sim.reset([seed])
        policy = GAPolicy(cfg)
        while sim.ei[0, C.T] < at:
            sim.step(policy(sim))
        inst = PC.plan_instance(sim, 0, cfg.plan_horizon_min)
        run = run_ga(inst, cfg, ga_state(seed, at))
        for q in np.argsort(run.costs[:, PC.R_J])[:5]:
            genes = run.population[q].reshape(sim.n_uav, -1)
            other = C.FireFightSim(sc, 1, "direct")
            other.reset([seed])
            for name in ("uf", "ui", "hf", "hi", "sf", "ef", "ei", "wp", "ring_inc", "ring_agg"):
                getattr(other, name)[:] = getattr(sim, name)
            flown = PC.fly_plan(other, 0, tasks_of(genes, inst.hot_ids), cfg.plan_horizon_min)
            assert run.costs[q] == pytest.approx(flown, rel=1e-12, abs=1e-12), (seed, at, q)


def test_model_within_15_percent_of_the_simulator_with_spread_on():
    """Static seeds 0-3, the GA's final populations at steps 0 and 18 (the full GA: these are the
    plans it flies), the 10 best distinct plans each, flown open-loop under 8 spread realisations:
    the median relative error of each component is at most 15 % (the model was designed on
    calibration seeds 20000+; `bench/bench_plan_model.py` reports more seeds)."""
    sc = load_scenario("static")
    cfg = load_ga_config("ga")
    rows = []
    for seed in range(4):
        for at in (0, 18):
            rows += final_population_errors(sc, seed, at, cfg, n_plans=10, realisations=8)
    err = np.abs(np.array([r["rel_err"] for r in rows]))
    assert len(rows) == 80
    median = np.median(err, axis=0)
    assert (median <= 0.15).all(), f"median relative error time/fire/fuel {median.round(3)}"
    assert (err[:, 0] > 0).mean() > 0.5  # spread on: the model is an estimate, not a copy


def _instance(suite="static", seed=0):
    sim = C.FireFightSim(load_scenario(suite), 1, "direct")
    sim.reset([seed])
    return PC.plan_instance(sim, 0, load_ga_config("ga").plan_horizon_min), sim


@pytest.mark.parametrize("config", ["ga_reduced", "ga"])
def test_ga_beats_random_search_at_equal_evaluations(config):
    """Static seed 0 at t = 0: the GA's best plan against the best of as many random plans (drawn
    as the GA draws its first population)."""
    cfg = load_ga_config(config)
    inst, sim = _instance()
    run = run_ga(inst, cfg, ga_state(0, 0))
    evaluations = cfg.population + cfg.generations * (cfg.population - cfg.elites)
    plans = random_population(ga_state(0, 1), evaluations, sim.n_uav * cfg.genes_per_uav, len(inst.hot_ids))
    random_best = PC.plan_costs(inst, plans, cfg.genes_per_uav)[:, PC.R_J].min()
    ga_best = run.costs[:, PC.R_J].min()
    assert ga_best < random_best, (ga_best, random_best)
    assert run.best_j[-1] == ga_best and np.all(np.diff(run.best_j) <= 0)  # elitism: never worse


def test_ga_plans_respect_the_constraints():
    """Every macro-action the model plans keeps the fuel above the reserve, flies to a hotspot only
    with water and ends each hotspot flight with a drop there, and no two UAVs hold one hotspot at
    once; flown in the simulator, no command is refused and every landing keeps the reserve."""
    cfg = load_ga_config("ga_reduced")
    for suite, seed in (("static", 1), ("dynamic-high", 2)):
        sc = load_scenario(suite)
        policy = GAPolicy(cfg)
        sim = C.FireFightSim(sc, 1, policy.flight_mode)
        sim.reset([seed])
        checked = 0
        while not sim.done[0] and sim.t[0] < 240:
            sim.step(policy(sim))
            run = policy.last_run.get(0)
            if run is None or sim.t[0] % cfg.decision_steps != 1:
                continue
            _, log = PC.plan_schedule(run.instance, run.best, cfg.genes_per_uav)
            assert (log[:, PC.LOG_FUEL_AFTER] >= sim.params[C.P_RESERVE] - 1e-6).all()
            held = {}
            for r in log:
                i, kind, step = int(r[PC.LOG_UAV]), int(r[PC.LOG_KIND]), int(r[PC.LOG_STEP])
                if kind == C.GOTO_HOTSPOT:
                    assert r[PC.LOG_WATER_AFTER] > 0
                    k = int(r[PC.LOG_TARGET])
                    assert all(end <= step for (kk, _), end in held.items() if kk == k), "two UAVs hold a hotspot"
                    held[(k, i)] = int(r[PC.LOG_END]) + 1  # held until the drop, the step after arrival
                    nxt = log[(log[:, PC.LOG_UAV] == i) & (log[:, PC.LOG_STEP] > step)]
                    if len(nxt):
                        assert nxt[0, PC.LOG_KIND] == C.DROP and nxt[0, PC.LOG_TARGET] == k
            checked += 1
        assert checked >= 5
        m = episode_metrics(sim, 0)
        assert m["refused_commands"] == 0, m["refused_by_reason"]
        assert m["min_landing_fuel_kg"] is None or m["min_landing_fuel_kg"] >= sim.params[C.P_RESERVE] - 1e-6


def test_ga_episode_is_deterministic_and_named_by_its_config():
    sc = load_scenario("static")
    a = run_episode(sc, 5, GAPolicy(load_ga_config("ga_reduced"))).metrics
    b = run_episode(sc, 5, GAPolicy(load_ga_config("ga_reduced"))).metrics
    assert a["trajectory_sha256"] == b["trajectory_sha256"]
    assert a["method"] == "ga_reduced" and a["flight_mode"] == "direct"
    assert not a["timed_out"] and a["drops"] > 0


def test_reduced_config_changes_only_the_generations():
    full, reduced = load_ga_config("ga"), load_ga_config("ga_reduced")
    assert reduced.generations < full.generations
    assert {k: v for k, v in vars(full).items() if k not in ("name", "generations")} == \
           {k: v for k, v in vars(reduced).items() if k not in ("name", "generations")}
    assert (full.genes_per_uav, full.population, full.tournament, full.crossover_prob, full.mutation_prob,
            full.generations) == (10, 100, 5, 0.8, 0.05, 500)  # paper §5.3
