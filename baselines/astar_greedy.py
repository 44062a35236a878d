"""A*+Greedy (paper §5.3): Greedy's assignment, with grid shortest paths around the no-fly zones.

The assignment rule is Greedy's, unchanged. Paths are shortest 8-connected paths on the 100 m
no-fly raster (diagonal step 99/70 = 1.4143 of a side step), as distance maps from each fixed site
(tcod's Dijkstra in C; the sites never move, so each map is computed once per episode and reused,
and a new hotspot's map is computed when it appears). Every minute the route of each assigned UAV,
position -> water -> hotspot -> base, is re-planned from the maps: the water source is the one with
the shortest grid route, and a UAV whose route would break the fuel reserve goes home to refuel.
The UAVs fly *planned* (the simulator's exact shortest path, never longer than the grid route);
the route lengths, read off the maps, are what the planner decides with (`grid_path` walks a map
down to the cells of the route itself).
"""

from __future__ import annotations

import time

import numpy as np
import tcod.path

from baselines.greedy import GreedyPolicy
from sim_node import core as C

SIDE, DIAG = 70, 99  # integer step costs: DIAG / SIDE = 1.41429 (sqrt 2 = 1.41421)
UNREACHABLE = np.iinfo(np.int32).max


class AStarGreedyPolicy(GreedyPolicy):
    name = "astar_greedy"
    flight_mode = "planned"

    def __init__(self):
        super().__init__()
        self.maps: dict = {}
        self.precompute_s: list[float] = []  # distance maps of the episode's first sites

    def __call__(self, sim: C.FireFightSim) -> np.ndarray:
        for b in range(sim.batch_size):
            if not sim.ei[b, C.ENV_DONE] and sim.ei[b, C.T] == 0:
                t0 = time.perf_counter()
                self._prepare(sim, b)
                self.precompute_s.append(time.perf_counter() - t0)
        return super().__call__(sim)

    def _prepare(self, sim, b) -> None:
        self.cost = {}
        self.maps = {k: v for k, v in self.maps.items() if k[0] != b}
        self.cost[b] = (sim.raster[b] == 0).astype(np.int32)  # 0 = impassable for tcod
        for site in range(sim.n_bases + sim.n_sources):
            self.site_map(sim, b, site)
        for k in np.flatnonzero(sim.hi[b, :, C.PRESENT]):
            self.site_map(sim, b, sim.n_bases + sim.n_sources + k)

    def _cell(self, sim, b, x, y):
        g = sim.raster.shape[1]
        cell = sim.params[C.P_CELL_KM]
        return min(g - 1, max(0, int(y / cell))), min(g - 1, max(0, int(x / cell)))

    def site_map(self, sim, b, site) -> np.ndarray:
        key = (b, site)
        if key not in self.maps:
            dist = np.full(sim.raster.shape[1:], UNREACHABLE, np.int32)
            dist[self._cell(sim, b, *sim.sites[b, site])] = 0
            tcod.path.dijkstra2d(dist, self.cost.get(b, (sim.raster[b] == 0).astype(np.int32)), SIDE, DIAG, out=dist)
            self.maps[key] = dist
        return self.maps[key]

    def grid_km(self, sim, b, site, x, y) -> float:
        d = self.site_map(sim, b, site)[self._cell(sim, b, x, y)]
        return np.inf if d == UNREACHABLE else d / SIDE * sim.params[C.P_CELL_KM]

    def grid_path(self, sim, b, site, x, y) -> np.ndarray:
        """The grid path (cells, row/col) from (x, y) down the site's distance map."""
        return tcod.path.hillclimb2d(self.site_map(sim, b, site), self._cell(sim, b, x, y), True, True)

    # ------------------------------------------------------------------ decisions
    def decide(self, sim, b) -> None:
        super().decide(sim, b)  # Greedy's assignment
        hot0 = sim.n_bases + sim.n_sources
        for k in np.flatnonzero(sim.hi[b, :, C.PRESENT]):  # a new hotspot: its map, once
            self.site_map(sim, b, hot0 + k)
        self.route_km = np.full(sim.n_uav, np.inf)
        self.route_source = np.full(sim.n_uav, -1)
        for i in np.flatnonzero(self.assignment[b] >= 0):
            self._plan(sim, b, i)

    def _plan(self, sim, b, i) -> None:
        """Grid route position -> (water) -> hotspot -> base, replanned every minute."""
        uf, ui = sim.uf[b], sim.ui[b]
        k = int(self.assignment[b, i])
        hot = sim.n_bases + sim.n_sources + k
        x, y = uf[i, C.UX], uf[i, C.UY]
        home = int(ui[i, C.HOME])
        hx, hy = sim.sites[b, hot]
        back = self.grid_km(sim, b, home, hx, hy)
        if uf[i, C.WATER] > 0:
            self.route_km[i] = self.grid_km(sim, b, hot, x, y) + back
            return
        best, best_s = np.inf, -1
        for s in range(sim.n_sources):
            if sim.sf[b, s, 2] < sim.params[C.P_Q_THRESH]:
                continue
            sx, sy = sim.sf[b, s, 0], sim.sf[b, s, 1]
            d = self.grid_km(sim, b, sim.n_bases + s, x, y) + self.grid_km(sim, b, hot, sx, sy)
            if d < best:
                best, best_s = d, s
        self.route_km[i] = best + back
        self.route_source[i] = best_s

    def nearest_source(self, sim, b, i) -> int:
        s = int(self.route_source[i]) if hasattr(self, "route_source") else -1
        return s if s >= 0 else super().nearest_source(sim, b, i)

    def execute(self, sim, b, i, t, tmp):
        k = int(self.assignment[b, i])
        ui = sim.ui[b]
        if k >= 0 and hasattr(self, "route_km") and not ui[i, C.AT_BASE] and (ui[i, C.TASK] < 0 or ui[i, C.DONE]):
            spend = sim.uf[b, i, C.FUEL] - sim.params[C.P_RESERVE]
            if sim.params[C.P_FUEL_PER_KM] * self.route_km[i] > spend and sim.ui[b, i, C.AT_HOT] != k:
                self.assignment[b, i] = -1  # back to the pool for the next minute
                return C.RETURN, 0  # the planned route would break the reserve: refuel first
        return super().execute(sim, b, i, t, tmp)
