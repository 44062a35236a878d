"""The calibration readings on hand-built cases, the verdict rule on constructed numbers, and
`firefight calibrate --runs 2` end to end (docs/assumptions.md, 'Calibration readings')."""

import math

import numpy as np
import pytest

from firefight.baselines.greedy import GreedyPolicy
from firefight.evaluation.calibrate import paper_rows, share_se, simulator_bounds, verdict
from firefight.cli import main
from sim_node import core as C
from sim_node.layout import sample_layout
from sim_node.scenario import load_scenario
from simkit import layout, scenario, sim_on, step, tiny


@pytest.mark.parametrize("rule", ["every_pair", "base_nearest", "source_nearest"])
@pytest.mark.parametrize("fire", [[0, 75], [70, 75]])
def test_layouts_meet_the_distance_rules_as_read(tmp_path, rule, fire):
    sc = scenario(tmp_path, water={"base_distance_rule": rule, "fire_distance_km": fire})
    lo, hi = sc.water.base_distance_km
    for seed in range(20000, 20012):
        lay = sample_layout(sc, seed)
        d = np.linalg.norm(lay.bases[:, None] - lay.sources[None], axis=2)  # (base, source)
        if rule == "every_pair":
            assert (d >= lo).all() and (d <= hi).all()
        elif rule == "base_nearest":
            assert (d.min(axis=1) >= lo).all() and (d.min(axis=1) <= hi).all() and (d >= lo).all()
        else:
            assert (d.min(axis=0) >= lo).all() and (d.min(axis=0) <= hi).all()
        far = np.linalg.norm(lay.sources - lay.fire_core, axis=1).max()
        assert fire[0] <= far <= fire[1]


def test_dynamic_wind_is_the_prevailing_force_3_with_fluctuations_growing_by_intensity():
    """Reading (b): the same 5 m/s mean in every dynamic suite, +-1/2/3 m/s redrawn each minute."""
    spans = []
    for suite, amp in (("dynamic-low", 1), ("dynamic-medium", 2), ("dynamic-high", 3)):
        sim = C.FireFightSim(load_scenario(suite), 1)
        sim.reset([20001])
        winds = []
        for _ in range(600):
            sim.step(sim.idle_commands())
            winds.append(sim.ef[0, C.WIND])
        w = np.array(winds)
        assert abs(w.mean() - 5.0) < 0.1 * amp + 0.05 and 5 - amp <= w.min() and w.max() <= 5 + amp
        assert len(np.unique(w[::6])) > 50  # redrawn every minute
        spans.append(w.max() - w.min())
    assert spans[0] < spans[1] < spans[2]  # monotone in intensity


def test_an_arrival_without_an_unused_slot_is_skipped(tmp_path):
    """slot_capacity 2: the arrival at step 6 finds both slots active and never appears; the one at
    step 12 finds a slot freed by a drop and appears."""
    sc = tiny(tmp_path, n_uav=1, n_hot=2, hotspots={"slot_capacity": 2, "arrival_interval_min": 1},
              time={"step_limit_min": 3})
    lay = layout(sc, [[0, 0]], [[1, 0]], [[2, 0], [50, 50], [60, 60], [61, 61]], [2000.0, 3000.0, 2500.0, 2500.0],
                 appear=[0, 0, 6, 12])
    sim = sim_on(sc, lay)
    while sim.ei[0, C.T] < 7:
        step(sim)
    assert sim.hi[0, 2, C.PRESENT] == 0 and sim.hi[0, 2, C.APPEAR_STEP] == -1 and sim.ei[0, C.ARRIVALS_SKIPPED] == 1
    sim.hf[0, 0, C.INTENSITY] = 50.0  # hotspot 0 is out: its slot is unused again
    while sim.ei[0, C.T] < 13:
        step(sim)
    assert sim.hi[0, 3, C.PRESENT] == 1 and sim.ei[0, C.ARRIVALS] == 1 and sim.ei[0, C.ARRIVALS_SKIPPED] == 1


@pytest.mark.parametrize("rule, intensity, allowed", [("fixed", 5000.0, 1), ("by_intensity", 5000.0, 3),
                                                       ("by_intensity", 2400.0, 1), ("by_intensity", 2600.0, 2)])
def test_uavs_per_hotspot_by_intensity(tmp_path, rule, intensity, allowed):
    """By intensity, a hotspot may be held by as many UAVs as the drops it still needs:
    ceil((I - 100) / (0.8 * 3000)); 5000 -> 3, 2600 -> 2, 2400 -> 1."""
    n = 4
    sc = tiny(tmp_path, n_uav=n, hotspots={"uavs_per_hotspot_rule": rule})
    lay = layout(sc, [[0, 0]], [[1, 0]], [[30, 0]], [intensity])
    sim = sim_on(sc, lay)
    sim.uf[0, :, C.WATER] = 3000.0  # all loaded at base
    refused = step(sim, *[(C.GOTO_HOTSPOT, 0)] * n)
    assert (refused == C.ACCEPTED).sum() == allowed and (refused[allowed:] == C.R_HOTSPOT_TAKEN).all()


def test_greedy_idle_means_ready_not_the_empty_uav_that_just_dropped(tmp_path):
    """UAV 0 has just dropped beside the hotspot (empty, no task); UAV 1 holds a full tank at the
    far lake. Read as 'idle = doing nothing', Greedy sends UAV 1, not the nearest empty one."""
    sc = tiny(tmp_path, n_uav=2, n_src=2, uav={"per_base": [2]})
    lay = layout(sc, [[0, 0]], [[40, 0], [5, 30]], [[42, 0]], [3000.0])
    sim = sim_on(sc, lay, flight_mode="direct")
    sim.uf[0, 0, C.UX], sim.uf[0, 0, C.UY] = 42.0, 0.0  # at the hotspot, empty
    sim.ui[0, 0, C.AT_BASE], sim.ui[0, 0, C.AT_HOT] = 0, 0
    sim.uf[0, 1, C.UX], sim.uf[0, 1, C.UY], sim.uf[0, 1, C.WATER] = 5.0, 30.0, 3000.0  # at lake 1, full
    sim.ui[0, 1, C.AT_BASE], sim.ui[0, 1, C.AT_SOURCE] = 0, 1
    g = GreedyPolicy()
    cmd = g(sim)
    assert g.assignment[0].tolist() == [-1, 0]
    assert cmd[0, 1].tolist() == [C.GOTO_HOTSPOT, 0] and cmd[0, 0].tolist() == [C.GOTO_WATER, 0]  # 0 refills


def test_verdict_rule_on_constructed_numbers():
    assert share_se(52.0) == pytest.approx(100 * math.sqrt(0.52 * 0.48 / 50))
    # |ours - paper| <= 2 sqrt(se_o^2 + se_p^2)
    assert verdict(45.0, 3.0, 52.0, 4.0, "equal") == ("pass", pytest.approx(10.0))
    assert verdict(41.0, 3.0, 52.0, 4.0, "equal")[0] == "miss"
    # one-sided targets are judged on the estimate: a wide interval does not rescue a miss
    assert verdict(22.3, 0.5, 22.35, 0.0, "at_most")[0] == "pass"
    assert verdict(22.4, 50.0, 22.35, 0.0, "at_most")[0] == "miss"
    assert verdict(50.0, 0.0, 50.0, 0.0, "at_least")[0] == "pass"
    assert verdict(49.0, 30.0, 50.0, 0.0, "at_least")[0] == "miss"
    assert verdict(0.0, 0.0, 100.0, 0.0, "report")[0] == "report"


def test_layout_bound_by_hand(tmp_path):
    """One base at (0, 0), one lake at (20, 0), one hotspot at (30, 0), 10 UAVs at 500 km/h:
    first drop 30 km / (500/60) + 20 s = 3.933 min; each later drop one 20 km cycle + 20 s
    = 2.733 min later, so the 10th drop is every UAV's first and the 26th the 3rd of six."""
    sc = tiny(tmp_path, n_uav=10)
    sim = sim_on(sc, layout(sc, [[0, 0]], [[20, 0]], [[30, 0]], [3000.0]))
    b = simulator_bounds(sim)
    first, cycle = 30 / (500 / 60) + 1 / 3, 20 / (500 / 60) + 1 / 3
    assert b["t10_min@500"] == pytest.approx(first)
    assert b["t26_min@500"] == pytest.approx(first + 2 * cycle)
    assert b["reachable_intensity_share"] == 1.0


def test_calibrate_runs_end_to_end(tmp_path):
    out = tmp_path / "cal"
    assert main(["calibrate", "--runs", "2", "--out", str(out), "--quiet"]) == 0  # every suite
    text = (out / "calibration.md").read_text()
    assert "| static | best rule method's median J at most Flat MAPPO's (A2) 22.35 |" in text
    assert "| scale-small | greedy containment close to 100 % | greedy | 99.96 |" in text
    assert (out / "static" / "rows.csv").exists() and (out / "static" / "bounds.json").exists()
    assert main(["calibrate", "--runs", "2", "--out", str(out), "--suites", "bogus"]) == 2


def test_the_papers_ga_rows_take_the_reduced_ga_where_only_that_ran():
    rows = [{"method": "ga_reduced", "status": "ok", "J": 30.0 + s, "mission_time_min": 60.0 + s,
             "containment_pct": 100.0} for s in range(3)]
    only_reduced = paper_rows({"dynamic-low": rows}, {}, 500.0)
    assert [r.method for r in only_reduced if "69.1" in r.figure] == ["ga_reduced"]
    full = [dict(r, method="ga") for r in rows]
    both = paper_rows({"dynamic-low": rows + full}, {}, 500.0)
    assert [r.method for r in both if "69.1" in r.figure] == ["ga"]
