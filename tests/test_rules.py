"""The simulator's rules on hand-built states, against numbers worked out by hand (docs/simulator.md)."""

import math

import numpy as np
import pytest

from sim_node import core as C
from sim_node.metrics import episode_metrics
from simkit import STEP_KM, layout, sim_on, step, tiny


@pytest.mark.parametrize("wind, slope, expected", [
    (5, 0, 0.15),            # the static benchmark: 0.05 + 0.02*5
    (0, 0, 0.05),
    (8, 45, 0.05 + 0.16 + 0.005),
    (5, 180, 0.16),          # inner clip: slope/90 capped at 1
    (5, -30, 0.15),          # inner clip: negative slope counts 0
    (20, 0, 0.35),           # outer clip: 0.45 capped at 0.35
    (15, 90, 0.35),
])
def test_spread_probability(wind, slope, expected):
    assert C.spread_probability(wind, slope, 0.05, 0.02, 0.01, 0.35) == pytest.approx(expected, abs=1e-12)


def test_spread_probability_lower_clip():
    assert C.spread_probability(5, 0, -0.3, 0.02, 0.01, 0.35) == 0.0


def test_full_drop_takes_2500_to_100_and_it_never_spreads_again(tmp_path):
    # p = 0.35 every step; a second, far hotspot keeps the episode going
    sc = tiny(tmp_path, n_hot=2, spread=True, fire={"p_base": 0.35})
    lay = layout(sc, [[0, 0]], [[0, 2 * STEP_KM]], [[2 * STEP_KM, 0], [50, 50]], [2500.0, 3000.0])
    sim = sim_on(sc, lay)
    sim.uf[0, 0, C.WATER] = 3000.0
    assert list(step(sim, (C.GOTO_HOTSPOT, 0))) == [C.ACCEPTED]
    step(sim)
    assert sim.ui[0, 0, C.AT_HOT] == 0
    sim.hf[0, 0, C.INTENSITY] = 2500.0  # undo the spread on the way to check 2500 - 0.8 * 3000
    burned = sim.hf[0, 0, C.BURNED]
    assert list(step(sim, C.DROP)) == [C.ACCEPTED]
    assert sim.hf[0, 0, C.INTENSITY] == pytest.approx(100.0)
    assert sim.uf[0, 0, C.WATER] == 0.0
    for _ in range(200):
        step(sim)
    assert sim.hf[0, 0, C.INTENSITY] == pytest.approx(100.0)
    assert sim.hf[0, 0, C.BURNED] == burned
    assert sim.hf[0, 1, C.INTENSITY] > 3000.0 * 1.05 ** 40  # the active one kept spreading


def test_spread_follows_the_seeded_draws(tmp_path):
    """Exactly the steps whose draw u < p grow the hotspot by 5% and 0.01 km^2."""
    from sim_node import rng
    sc = tiny(tmp_path, spread=True)
    lay = layout(sc, [[0, 0]], [[0, 30]], [[30, 0]], [3000.0])
    sim = sim_on(sc, lay, seed=11)
    expected_i, expected_b = 3000.0, 0.0
    for t in range(60):
        if rng.uniform(11, rng.STREAM_SPREAD, t, 0) < 0.15:
            expected_i *= 1.05
            expected_b += 0.01
        step(sim)
        assert sim.hf[0, 0, C.INTENSITY] == pytest.approx(expected_i)
        assert sim.hf[0, 0, C.BURNED] == pytest.approx(expected_b)
    assert 3000.0 < expected_i  # some steps spread


@pytest.mark.parametrize("water, rate, steps", [(0, 150, 2), (1500, 150, 1), (2900, 150, 1),
                                                (0, 100, 3), (600, 40, 6)])
def test_scoop_time_is_missing_water_over_rate(tmp_path, water, rate, steps):
    sc = tiny(tmp_path, uav={"scoop_rate_kg_s": rate})
    lay = layout(sc, [[0, 0]], [[STEP_KM, 0]], [[30, 30]], [3000.0])
    sim = sim_on(sc, lay)
    step(sim, (C.GOTO_WATER, 0))
    assert sim.ui[0, 0, C.AT_SOURCE] == 0
    sim.uf[0, 0, C.WATER] = water
    n = 0
    step(sim, C.SCOOP)
    n += 1
    while sim.ui[0, 0, C.DONE] == 0:
        step(sim)
        n += 1
    assert n == math.ceil((3000 - water) / rate / 10) == steps
    assert sim.uf[0, 0, C.WATER] == 3000.0


def test_scoop_refused_where_quality_below_threshold(tmp_path):
    sc = tiny(tmp_path, n_src=2)
    lay = layout(sc, [[0, 0]], [[STEP_KM, 0], [0, STEP_KM]], [[30, 30]], [3000.0], quality=[0.59, 0.6])
    sim = sim_on(sc, lay)
    assert list(step(sim, (C.GOTO_WATER, 0))) == [C.R_SOURCE_UNUSABLE]
    assert list(step(sim, (C.GOTO_WATER, 1))) == [C.ACCEPTED]  # Q = 0.6 is usable (>=)
    assert list(step(sim, C.SCOOP)) == [C.ACCEPTED]


def test_infeasible_commands_are_refused_with_reason_and_counted(tmp_path):
    sc = tiny(tmp_path)
    lay = layout(sc, [[0, 0]], [[10, 0]], [[20, 0]], [3000.0])
    sim = sim_on(sc, lay)
    assert list(step(sim, C.SCOOP)) == [C.R_NOT_AT_SOURCE]
    assert list(step(sim, (C.GOTO_HOTSPOT, 0))) == [C.R_NO_WATER]  # base -> water -> hotspot
    assert list(step(sim, C.DROP)) == [C.R_NOT_AT_HOTSPOT]
    assert list(step(sim, (C.GOTO_WATER, 7))) == [C.R_BAD_TARGET]
    assert list(step(sim, (9, 0))) == [C.R_UNKNOWN]
    m = episode_metrics(sim)
    assert m["refused_commands"] == 5
    assert m["refused_by_reason"] == {"unknown_command": 1, "bad_target": 1, "not_at_source": 1,
                                      "no_water": 1, "not_at_hotspot": 1}
    # a refused command leaves the UAV as it was: still at base, nothing running
    assert sim.ui[0, 0, C.AT_BASE] == 1 and sim.ui[0, 0, C.TASK] == C.CONTINUE


def test_sortie_that_would_break_the_reserve_is_refused(tmp_path):
    sc = tiny(tmp_path)
    lay = layout(sc, [[0, 0]], [[50, 0]], [[60, 0]], [3000.0])
    sim = sim_on(sc, lay)
    need = 6 * (50 + 50)  # out to the source and home again
    sim.uf[0, 0, C.FUEL] = 300 + need - 1
    assert list(step(sim, (C.GOTO_WATER, 0))) == [C.R_FUEL]
    sim.uf[0, 0, C.FUEL] = 300 + need
    assert list(step(sim, (C.GOTO_WATER, 0))) == [C.ACCEPTED]


def test_hotspot_sortie_counts_the_way_home(tmp_path):
    sc = tiny(tmp_path)
    lay = layout(sc, [[0, 0]], [[40, 0]], [[40, 30]], [3000.0])
    sim = sim_on(sc, lay)
    sim.uf[0, 0, C.UX] = 40.0
    sim.ui[0, 0, C.AT_BASE] = 0
    sim.ui[0, 0, C.AT_SOURCE] = 0
    sim.uf[0, 0, C.WATER] = 3000.0
    sim.uf[0, 0, C.FUEL] = 300 + 6 * (30 + 50) - 0.5  # 30 km there, 50 km home from (40, 30)
    assert list(step(sim, (C.GOTO_HOTSPOT, 0))) == [C.R_FUEL]
    sim.uf[0, 0, C.FUEL] += 0.5
    assert list(step(sim, (C.GOTO_HOTSPOT, 0))) == [C.ACCEPTED]


def test_one_uav_per_hotspot_unless_relaxed(tmp_path):
    for limit, second in ((1, C.R_HOTSPOT_TAKEN), (2, C.ACCEPTED)):
        sc = tiny(tmp_path, n_uav=2, hotspots={"max_uavs_per_hotspot": limit})
        lay = layout(sc, [[0, 0]], [[10, 0]], [[20, 0]], [3000.0])
        sim = sim_on(sc, lay)
        sim.uf[0, :, C.WATER] = 3000.0
        assert list(step(sim, (C.GOTO_HOTSPOT, 0), (C.GOTO_HOTSPOT, 0))) == [C.ACCEPTED, second]


def test_flight_moves_at_cruise_speed_and_burns_fuel_per_km(tmp_path):
    sc = tiny(tmp_path)
    lay = layout(sc, [[0, 0]], [[10 * STEP_KM, 0]], [[30, 30]], [3000.0])
    sim = sim_on(sc, lay)
    step(sim, (C.GOTO_WATER, 0))
    assert sim.uf[0, 0, C.UX] == pytest.approx(STEP_KM)
    assert sim.uf[0, 0, C.FUEL] == pytest.approx(3000 - 6 * STEP_KM)
    for _ in range(9):
        step(sim)
    assert sim.ui[0, 0, C.AT_SOURCE] == 0 and sim.ui[0, 0, C.DONE] == 1
    assert sim.ef[0, C.FUEL_TOTAL] == pytest.approx(6 * 10 * STEP_KM)


def test_hand_worked_episode_J_and_containment(tmp_path):
    """base -(2 steps)- source -(2 steps)- hotspot, I0 = 2000, spread off; worked by hand:
    steps 1-2 fly, 3-4 scoop (1500 kg/step), 5-6 fly, 7 drop -> I = max(0, 2000 - 2400) = 0, done.
    J_time = 7*10/60; J_fire = (7*2000 + 0) * (10/60) / 2000 = 7/6; fuel = 4 steps * 1.389 km * 6."""
    sc = tiny(tmp_path)
    lay = layout(sc, [[0, 0]], [[2 * STEP_KM, 0]], [[4 * STEP_KM, 0]], [2000.0])
    sim = sim_on(sc, lay)
    plan = [(C.GOTO_WATER, 0), None, C.SCOOP, None, (C.GOTO_HOTSPOT, 0), None, C.DROP]
    for c in plan:
        assert not sim.done[0]
        assert list(step(sim, c)) == [C.ACCEPTED]
    assert sim.done[0] and not sim.ei[0, C.TIMED_OUT]
    m = episode_metrics(sim)
    fuel_kg = 6 * 4 * STEP_KM
    assert m["steps"] == 7
    assert m["J_time"] == pytest.approx(7 / 6)
    assert m["J_fire"] == pytest.approx(7 / 6)
    assert m["J_cost"] == pytest.approx(fuel_kg / 1000)
    assert m["J"] == pytest.approx(0.4 * 7 / 6 + 0.4 * 7 / 6 + 0.2 * fuel_kg / 1000)
    assert m["containment_pct"] == 100.0
    assert m["response_time_min"] == pytest.approx(7 / 6)
    assert (m["drops"], m["effective_drops"], m["water_dropped_t"]) == (1, 1, 3.0)
    assert m["idle_ratio"] == 0.0


def test_timeout_counts_the_limit_and_partial_containment(tmp_path):
    """I0 = 3000, one drop leaves 600; the episode times out at the 2 min limit (12 steps):
    containment = 100 * (1 - 600/3000) = 80; J_fire = (6*3000 + 6*600 + 600) * (1/6) / 3000."""
    sc = tiny(tmp_path, time={"step_limit_min": 2})
    lay = layout(sc, [[0, 0]], [[2 * STEP_KM, 0]], [[4 * STEP_KM, 0]], [3000.0])
    sim = sim_on(sc, lay)
    for c in [(C.GOTO_WATER, 0), None, C.SCOOP, None, (C.GOTO_HOTSPOT, 0), None, C.DROP]:
        step(sim, c)
    while not sim.done[0]:
        step(sim)
    m = episode_metrics(sim)
    assert m["timed_out"] and m["steps"] == 12 and m["mission_time_min"] == 2.0
    assert m["containment_pct"] == pytest.approx(80.0)
    assert m["J_fire"] == pytest.approx((7 * 3000 + 6 * 600) / 6 / 3000)


def test_idle_ratio_counts_operational_uavs_at_base(tmp_path):
    sc = tiny(tmp_path, n_uav=2, time={"step_limit_min": 1})
    lay = layout(sc, [[0, 0]], [[30, 0]], [[40, 0]], [3000.0])
    sim = sim_on(sc, lay)
    step(sim, (C.GOTO_WATER, 0), None)  # UAV 0 flies, UAV 1 waits at base for all 6 steps
    while not sim.done[0]:
        step(sim)
    assert episode_metrics(sim)["idle_ratio"] == pytest.approx(6 / 12)


def test_landing_refuels_and_keeps_the_reserve(tmp_path):
    sc = tiny(tmp_path)
    lay = layout(sc, [[0, 0]], [[20, 0]], [[40, 0]], [3000.0])
    sim = sim_on(sc, lay)
    step(sim, (C.GOTO_WATER, 0))
    while sim.ui[0, 0, C.DONE] == 0:
        step(sim)
    step(sim, C.RETURN)
    while sim.ui[0, 0, C.AT_BASE] == 0:
        step(sim)
    assert sim.so[0, 0, C.SO_LANDED] == 1
    assert sim.ef[0, C.LANDING_FUEL_MIN] == pytest.approx(3000 - 6 * 40)
    assert sim.uf[0, 0, C.FUEL] == 3000.0
    assert sim.ui[0, 0, C.STATUS] == C.ST_STANDBY


def test_return_while_at_base_is_standby(tmp_path):
    sc = tiny(tmp_path)
    sim = sim_on(sc, layout(sc, [[0, 0]], [[20, 0]], [[40, 0]], [3000.0]))
    assert list(step(sim, C.RETURN)) == [C.ACCEPTED]
    assert sim.ei[0, C.LANDINGS] == 0 and sim.ui[0, 0, C.STATUS] == C.ST_STANDBY


def test_running_macro_action_runs_to_completion(tmp_path):
    sc = tiny(tmp_path)
    lay = layout(sc, [[0, 0]], [[10 * STEP_KM, 0]], [[30, 30]], [3000.0])
    sim = sim_on(sc, lay)
    step(sim, (C.GOTO_WATER, 0))
    step(sim)                      # CONTINUE keeps flying
    step(sim, (C.GOTO_WATER, 0))   # re-issuing the running macro-action continues it
    assert sim.uf[0, 0, C.UX] == pytest.approx(3 * STEP_KM)
    assert list(step(sim, C.RETURN)) == [C.R_BUSY]  # another one cannot replace it...
    assert sim.uf[0, 0, C.UX] == pytest.approx(4 * STEP_KM)
    while sim.ui[0, 0, C.DONE] == 0:
        step(sim)
    assert list(step(sim, C.RETURN)) == [C.ACCEPTED]  # ...once it is done, anything feasible goes


def test_flight_to_a_hotspot_that_went_out_can_be_replaced(tmp_path):
    sc = tiny(tmp_path, n_uav=2, n_hot=2, hotspots={"max_uavs_per_hotspot": 2})
    lay = layout(sc, [[0, 0]], [[5, 0]], [[0, 20 * STEP_KM], [STEP_KM, 0]], [2000.0, 3000.0])
    sim = sim_on(sc, lay)
    sim.uf[0, :, C.WATER] = 3000.0
    step(sim, (C.GOTO_HOTSPOT, 0), (C.GOTO_HOTSPOT, 1))
    assert list(step(sim, (C.GOTO_HOTSPOT, 1), None)) == [C.R_BUSY, C.ACCEPTED]
    sim.hf[0, 0, C.INTENSITY] = 50.0  # put out by someone else
    assert list(step(sim, (C.GOTO_HOTSPOT, 1), None)) == [C.ACCEPTED, C.ACCEPTED]
    assert sim.ui[0, 0, C.TARGET] == 1


def test_failed_uav_returns_and_is_repaired_after_landing(tmp_path):
    """Failure draws come from the seed; find the first one and check the return and repair."""
    from sim_node import rng
    sc = tiny(tmp_path, uav={"failure_prob_per_10min": 0.5, "repair_min": 1},
              time={"step_limit_min": 60})
    p_step = 1 - 0.5 ** (1 / 60)

    def first_failure(seed):
        return next(t for t in range(1, 10_000) if rng.uniform(seed, rng.STREAM_FAILURE, t, 0) < p_step)

    def second_failure(seed):
        t0 = first_failure(seed)
        return next(t for t in range(t0 + 1, 10_000) if rng.uniform(seed, rng.STREAM_FAILURE, t, 0) < p_step)

    # fails on the way out, and not again before it is repaired
    seed = next(s for s in range(500) if 5 <= first_failure(s) < 90 and second_failure(s) > 2 * first_failure(s) + 20)
    t_fail = first_failure(seed)
    lay = layout(sc, [[0, 0]], [[100 * STEP_KM, 0]], [[0, 100 * STEP_KM]], [3000.0])
    sim = sim_on(sc, lay, seed=seed)
    assert list(step(sim, (C.GOTO_WATER, 0))) == [C.ACCEPTED]
    while sim.ei[0, C.T] < t_fail:
        step(sim)
    assert sim.ui[0, 0, C.FAILED] == 1 and sim.ui[0, 0, C.TASK] == C.RETURN
    assert sim.event_causes() == ["uav_failure"]
    assert list(step(sim, (C.GOTO_WATER, 0))) == [C.R_FAILED]
    out = sim.uf[0, 0, C.UX]
    assert out == pytest.approx((t_fail - 1) * STEP_KM)  # the refused command did not turn it
    while sim.ui[0, 0, C.AT_BASE] == 0:
        step(sim)
    landed = sim.ei[0, C.T]
    assert sim.ui[0, 0, C.STATUS] == C.ST_REPAIRING
    while sim.ui[0, 0, C.FAILED] == 1 and not sim.done[0]:
        assert list(step(sim, (C.GOTO_WATER, 0)))[0] in (C.R_REPAIRING, C.ACCEPTED)
    assert sim.ei[0, C.FAILURES] == 1  # the seed was chosen so no second failure interferes
    assert sim.ei[0, C.T] - landed == 6  # 1 min repair = 6 steps on the ground after landing


def test_fuel_never_negative_and_reserve_on_every_landing_under_random_commands():
    """Random (mostly infeasible) commands on the dynamic-high suite never break the fuel rules."""
    from sim_node.scenario import load_scenario
    sc = load_scenario("dynamic-high")
    sim = C.FireFightSim(sc, 4)
    sim.reset([0, 1, 2, 3])
    gen = np.random.default_rng(0)
    checked = 0
    while not sim.done.all() and sim.t.max() < 1500:
        cmd = np.stack([gen.integers(-1, 5, size=(4, sim.n_uav)),
                        gen.integers(0, 8, size=(4, sim.n_uav))], axis=-1)
        sim.step(cmd)
        assert (sim.uf[:, :, C.FUEL] >= 0).all()
        assert (sim.ef[:, C.LANDING_FUEL_MIN] >= 300 - 1e-6).all()
        # airborne UAVs can always still get home with the reserve
        checked += _assert_way_home_affordable(sim)
    assert checked > 10_000  # UAV-steps in the air, each checked
    assert sim.ei[:, C.LANDINGS].sum() > 0 and sim.refusals[:, 1:].sum() > 0


def test_way_home_stays_affordable_under_the_reference_policy():
    """The same invariant where it is tight: the reference policy sends UAVs out to the edge of the
    sortie rule, so some land with barely more than the 300 kg reserve."""
    from firefight.baselines.reference import ReferencePolicy
    from sim_node.scenario import load_scenario
    sim = C.FireFightSim(load_scenario("dynamic-high"), 8)
    sim.reset(list(range(8)))
    policy = ReferencePolicy()
    while not sim.done.all():
        sim.step(policy(sim))
        _assert_way_home_affordable(sim)
    assert sim.ef[:, C.LANDING_FUEL_MIN].min() < 300 + 5  # it did fly close to the reserve


def _assert_way_home_affordable(sim) -> int:
    """For every UAV not at its base: fuel - e_f * (its shortest path home from where it is now, the
    flight mode's own planner: site tables at a site, the visibility graph mid-air) >= F_reserve,
    up to the sortie rule's rounding slack. Returns how many UAVs it checked."""
    tmp = np.zeros((sim.wp.shape[2], 2))
    fuel_per_km, reserve = sim.params[C.P_FUEL_PER_KM], sim.params[C.P_RESERVE]
    airborne = np.argwhere(sim.ui[:, :, C.AT_BASE] == 0)
    for b, i in airborne:
        length, _ = C.plan(b, i, sim.ui[b, i, C.HOME], sim.uf, sim.ui, sim.ei, sim.geo, tmp)
        left = sim.uf[b, i, C.FUEL] - fuel_per_km * length
        assert left >= reserve - 2 * C.FUEL_TOL, (
            f"env {b} UAV {i} at step {sim.t[b]}: {left:.6f} kg left on landing, home {length:.3f} km away")
    return len(airborne)
