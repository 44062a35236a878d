"""The grid A* behind A*+Greedy against an independent shortest-path oracle (scipy's Dijkstra on
the same 8-connected graph without corner cutting), on random grids and on the suites' layouts."""

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from firefight.baselines.astar_greedy import AStarGreedyPolicy
from firefight.baselines.grid_astar import DIAG, SIDE, GridAStar
from sim_node import core as C
from sim_node.scenario import load_scenario


def oracle(blocked: np.ndarray, start: tuple) -> np.ndarray:
    """Route costs from `start` to every cell (inf: unreachable)."""
    rows, cols = blocked.shape
    free = ~blocked
    index = np.arange(blocked.size).reshape(rows, cols)
    src, dst, cost = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1, c0, c1 = max(0, -dr), rows - max(0, dr), max(0, -dc), cols - max(0, dc)
        ok = free[r0:r1, c0:c1] & free[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
        if dr and dc:  # a diagonal move needs both cells beside it free
            ok &= free[r0 + dr:r1 + dr, c0:c1] & free[r0:r1, c0 + dc:c1 + dc]
        a, b = index[r0:r1, c0:c1][ok], index[r0 + dr:r1 + dr, c0 + dc:c1 + dc][ok]
        src += [a, b]
        dst += [b, a]
        cost += [np.full(a.size, DIAG if dr and dc else SIDE)] * 2
    graph = coo_matrix((np.concatenate(cost), (np.concatenate(src), np.concatenate(dst))),
                       shape=(blocked.size, blocked.size)).tocsr()
    return dijkstra(graph, indices=start[0] * cols + start[1]).reshape(rows, cols)


def check_route(blocked, grid, start, goal, want):
    got = grid.cost(start, goal)
    assert got == want, (start, goal)
    if got < 0:
        assert len(grid.path(start, goal)) == 0
        return
    path = grid.path(start, goal)
    assert tuple(path[0]) == start and tuple(path[-1]) == goal
    assert not blocked[path[:, 0], path[:, 1]].any()
    steps = np.abs(np.diff(path, axis=0))
    if len(steps):
        assert (steps.max(axis=1) == 1).all()
    diagonal = steps.sum(axis=1) == 2
    assert int(diagonal.sum()) * DIAG + int((~diagonal).sum()) * SIDE == got


@pytest.mark.parametrize("kind", ["noise", "blobs"])
def test_routes_match_dijkstra_on_random_grids(kind):
    rng = np.random.default_rng(7 if kind == "noise" else 8)
    for _ in range(60):
        rows, cols = (int(v) for v in rng.integers(3, 40, 2))
        if kind == "noise":
            blocked = rng.random((rows, cols)) < rng.uniform(0, 0.5)
        else:  # ellipses, like the rasterised no-fly zones, overlapping at times
            blocked = np.zeros((rows, cols), bool)
            yy, xx = np.mgrid[:rows, :cols] + 0.5
            for _ in range(int(rng.integers(1, 5))):
                cy, cx, ry, rx = rng.uniform(0, rows), rng.uniform(0, cols), *rng.uniform(1, 8, 2)
                blocked |= ((yy - cy) / ry) ** 2 + ((xx - cx) / rx) ** 2 < 1
        grid = GridAStar(blocked)
        for _ in range(4):
            start = (int(rng.integers(rows)), int(rng.integers(cols)))
            goal = (int(rng.integers(rows)), int(rng.integers(cols)))
            d = oracle(blocked, start)[goal]
            want = -1 if blocked[start] or blocked[goal] or not np.isfinite(d) else int(d)
            check_route(blocked, grid, start, goal, want)


def test_routes_between_sites_match_dijkstra_on_a_suite_layout():
    """Every leg between the sites of a scale-small layout (its raster, 600 x 600 cells)."""
    sim = C.FireFightSim(load_scenario("scale-small"), 1, "planned")
    sim.reset([3])
    blocked = sim.raster[0] != 0
    assert blocked.any()
    n_sites = sim.n_bases + sim.n_sources + sim.n_hotspots
    cells = np.array(AStarGreedyPolicy.cells(sim, sim.sites[0, :n_sites]))
    grid = GridAStar(sim.raster[0])
    detours = 0
    for i in range(sim.n_bases + sim.n_sources):  # from each base and source
        dist = oracle(blocked, tuple(cells[i]))
        for j in range(n_sites):
            goal = tuple(cells[j])
            check_route(blocked, grid, tuple(cells[i]), goal, int(dist[goal]))
            dr, dc = np.abs(cells[j] - cells[i])
            detours += int(dist[goal]) > DIAG * min(dr, dc) + SIDE * abs(dr - dc)
    assert detours > 0  # some legs do have to go round a no-fly zone


def test_grid_reload_keeps_answers_exact():
    """A new episode's grid loaded into the same buffers gives the new grid's routes."""
    open_grid = np.zeros((20, 20), np.uint8)
    grid = GridAStar(open_grid)
    assert grid.cost((0, 0), (19, 0)) == 19 * SIDE
    walled = open_grid.copy()
    walled[10, :19] = 1
    grid.load(walled)
    assert grid.cost((0, 0), (19, 0)) == int(oracle(walled != 0, (0, 0))[19, 0])
    assert grid.cost((0, 0), (0, 0)) == 0
    walled[10, 19] = 1
    grid.load(walled)
    assert grid.cost((0, 0), (19, 0)) == -1


def test_a_cell_off_the_grid_is_refused_by_name():
    grid = GridAStar(np.zeros((5, 8), np.uint8))
    with pytest.raises(ValueError, match=r"goal cell \(5, 0\) is off the 5 x 8 grid"):
        grid.cost((0, 0), (5, 0))
    with pytest.raises(ValueError, match="start cell"):
        grid.path((0, -1), (1, 1))
    assert grid.cost((0, 0), (4, 7)) == 4 * DIAG + 3 * SIDE  # and the grid still answers
