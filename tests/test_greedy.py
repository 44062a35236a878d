"""Greedy's assignment on a hand-built case, and its sorties."""

import math

import numpy as np
import pytest


from firefight.baselines.greedy import GreedyPolicy
from sim_node import core as C
from sim_node.scenario import load_scenario
from simkit import layout, sim_on, tiny


def test_greedy_choice_on_two_uavs_three_hotspots(tmp_path):
    """Scores 0.7*I/I_max + 0.3*(1 - d/d_max), d to the nearest idle UAV, d_max = 100*sqrt(2):
    H0 (4000 at 50,50): 0.7 + 0.3*(1 - 70.71/141.42) = 0.85
    H1 (2000 at 10,0):  0.35 + 0.3*(1 - 10/141.42)   = 0.629
    H2 (3000 at 90,0):  0.525 + 0.3*(1 - 10/141.42)  = 0.804
    so H0 first (both UAVs 70.7 km away: the lower index, UAV 0), then H2 takes UAV 1; H1 waits."""
    sc = tiny(tmp_path, n_uav=2, n_hot=3, uav={"per_base": [1, 1]})
    lay = layout(sc, [[0, 0], [100, 0]], [[50, 10]], [[50, 50], [10, 0], [90, 0]], [4000.0, 2000.0, 3000.0])
    sim = sim_on(sc, lay, flight_mode="direct")
    g = GreedyPolicy()
    cmd = g(sim)
    score = _documented_scores(sim, idle=[0, 1])
    assert score == pytest.approx([0.85, 0.629, 0.804], abs=1e-3)
    assert np.argsort(-score).tolist() == [0, 2, 1]
    assert g.assignment[0].tolist() == [0, 2]
    # both go for water first (empty tanks), to the nearest usable source
    assert cmd[0].tolist() == [[C.GOTO_WATER, 0], [C.GOTO_WATER, 0]]


@pytest.mark.parametrize("i_near, chosen", [(3000.0, 1), (2800.0, 0)])
def test_greedy_score_trades_intensity_against_distance(tmp_path, i_near, chosen):
    """One idle UAV at (0, 0), two hotspots: H0 the hotter (4000) but 99 km away, H1 10 km away.
    By intensity alone H0 wins, by distance alone H1; the weighted score turns at I1 ~ 2921:
    I1 = 3000: H0 0.7 + 0.3*(1 - 99/141.42) = 0.790 < H1 0.525 + 0.3*(1 - 10/141.42) = 0.804;
    I1 = 2800: H1 0.490 + 0.279 = 0.769 < H0 0.790. The one UAV goes to the top-scored hotspot."""
    sc = tiny(tmp_path, n_uav=1, n_hot=2)
    lay = layout(sc, [[0, 0]], [[5, 5]], [[99, 0], [10, 0]], [4000.0, i_near])
    sim = sim_on(sc, lay, flight_mode="direct")
    score = _documented_scores(sim, idle=[0])
    assert int(np.argmax(score)) == chosen and abs(score[0] - score[1]) > 0.01
    g = GreedyPolicy()
    g(sim)
    assert g.assignment[0].tolist() == [chosen]


def _documented_scores(sim, idle):
    """The score of the module docstring, from env 0's state: 0.7*I/I_max + 0.3*(1 - d/d_max), d
    from each hotspot to its nearest idle UAV, d_max the map diagonal (every hotspot free)."""
    hf, uf = sim.hf[0, :sim.n_scheduled], sim.uf[0]  # the layout's hotspots (not those kept for injected fires)
    d = np.hypot(hf[:, C.HX][:, None] - uf[idle, C.UX][None], hf[:, C.HY][:, None] - uf[idle, C.UY][None])
    i = hf[:, C.INTENSITY]
    return 0.7 * i / i.max() + 0.3 * (1 - d.min(axis=1) / (math.sqrt(2) * sim.scenario.map.side_km))


def test_greedy_sortie_drops_and_frees_the_uav(tmp_path):
    sc = tiny(tmp_path, n_hot=1)
    lay = layout(sc, [[0, 0]], [[5, 0]], [[10, 0]], [3000.0])
    sim = sim_on(sc, lay, flight_mode="direct")
    g = GreedyPolicy()
    drops_at = None
    for t in range(40):
        sim.step(g(sim))
        if sim.so[0, 0, C.SO_DROP_HOT] == 0 and drops_at is None:
            drops_at = t
            assert g.assignment[0, 0] == -1  # free again after the drop
    assert drops_at is not None and sim.refusals[0, 1:].sum() == 0
    assert sim.ei[0, C.DROPS] >= 2  # reassigned at a later minute for the second drop


def test_greedy_flies_direct_and_records_decision_times():
    sc = load_scenario("static")
    from firefight.evaluation.methods import make_method
    m = make_method("greedy", sc)
    r = m.run(1).metrics
    assert r["flight_mode"] == "direct" and r["drops"] > 0 and r["refused_commands"] == 0
    assert len(m.policy.decision_times) >= r["steps"] // 6


def test_astar_grid_path_is_optimal_and_avoids_nofly(tmp_path):
    """8-connected grid route around a wall: exact against a hand count, and the path never enters
    a no-fly cell."""
    import numpy as np

    from firefight.baselines.astar_greedy import AStarGreedyPolicy
    from firefight.baselines.grid_astar import DIAG, SIDE
    wall = [[4.0, 2.0], [4.2, 2.0], [4.2, 8.0], [4.0, 8.0]]  # 200 m x 6 km wall at x = 4 km, CCW
    sc = tiny(tmp_path, n_hot=1, map={"side_km": 10, "cell_m": 100, "reference_side_km": 100},
              nofly={"zones": 1, "ravines": 0})
    lay = layout(sc, [[0, 5]], [[1, 5]], [[8, 5]], [3000.0], polygons=[wall])
    sim = sim_on(sc, lay)
    p = AStarGreedyPolicy()
    raster = sim.raster[0]
    assert raster[20:80, 40:42].all() and not raster[19, 40] and not raster[80, 40] and not raster[50, 39]
    source, hot = p.cells(sim, [[1.05, 5.05], [8.05, 5.05]])
    assert (source, hot) == ((50, 10), (50, 80))
    path = p.grid(sim, 0).path(source, hot)
    assert tuple(path[0]) == source and tuple(path[-1]) == hot
    assert not raster[path[:, 0], path[:, 1]].any()
    steps = np.diff(path, axis=0)
    assert (np.abs(steps).max(axis=1) == 1).all()  # 8-connected moves
    diagonal = np.abs(steps).sum(axis=1) == 2
    a, z = path[:-1][diagonal], path[1:][diagonal]
    assert not raster[a[:, 0], z[:, 1]].any() and not raster[z[:, 0], a[:, 1]].any()  # no corner cut
    # Shortest route from cell (50,10) to (50,80) past the wall (rows 20-79, cols 40-41), round its
    # lower end (the upper end, row 19, is one row further). No corner may be cut, so the route
    # must step along row 80 from col 39 to col 42: 29 diagonal + 1 straight down to (80,39),
    # 3 straight to (80,42), then 30 diagonal + 8 straight up to (50,80).
    expected = 59 * DIAG + 12 * SIDE
    assert p.leg_km(sim, 0, source, hot) == pytest.approx(expected / SIDE * 0.1, abs=1e-9)
    assert (len(path) - 1, int(diagonal.sum())) == (71, 59)
