"""A*+Greedy (paper §5.3): Greedy's assignment, with grid shortest routes around the no-fly zones.

The assignment rule is Greedy's, unchanged. Every minute the route of each assigned UAV, position
-> water -> hotspot -> base, is re-planned with A* on the 100 m no-fly raster (8-connected, exact:
`firefight/baselines/grid_astar.py`): the water source is the one with the shortest grid route, and a UAV
whose route would break the fuel reserve goes home to refuel.

A route is planned from where the UAV next acts: its present cell when it is idle, else the site
its running macro-action flies to (macro-actions run to completion, so that is where it will be
when the route is used). Routes therefore join fixed sites, and each leg's length is searched once
per episode and remembered; only a UAV left between sites (its hotspot went out under it) costs a
fresh search. Sources are tried in order of a lower bound on their route (octile distance, or the
leg already known) and the search stops once no untried source can beat the best route found.
The grid is indexed inside the first decision of an episode, so the timed decisions carry all of
the planner's work. The UAVs fly *planned* (the simulator's exact shortest path, never longer than
the grid route); the grid route lengths are what the planner decides with.
"""

from __future__ import annotations

import numpy as np

from firefight.baselines.greedy import GreedyPolicy
from firefight.baselines.grid_astar import SIDE, GridAStar, octile
from sim_node import core as C


class AStarGreedyPolicy(GreedyPolicy):
    name = "astar_greedy"
    flight_mode = "planned"

    def __init__(self):
        super().__init__()
        self.grids: dict[int, GridAStar] = {}
        self.loaded: set[int] = set()       # environments whose grid holds this episode's raster
        self.site_cells: dict[int, list] = {}
        self.legs: dict[tuple, float] = {}  # (env, cell, cell) -> km, either way round; this episode's
        # env -> per UAV, from its last decision: grid route km (inf: none) and the water source chosen
        self.route_km: dict[int, np.ndarray] = {}
        self.route_source: dict[int, np.ndarray] = {}

    def __call__(self, sim: C.FireFightSim) -> np.ndarray:
        for b in range(sim.batch_size):
            if not sim.ei[b, C.ENV_DONE] and sim.ei[b, C.T] == 0:  # a new episode: forget the last one's routes
                self.loaded.discard(b)
                self.legs = {k: v for k, v in self.legs.items() if k[0] != b}
                self.route_km.pop(b, None)
                self.route_source.pop(b, None)
        return super().__call__(sim)

    def grid(self, sim, b) -> GridAStar:
        """Environment b's search grid, indexed on first use in an episode (inside a timed decision),
        with the cells of the episode's sites (they never move)."""
        if b not in self.loaded:
            if b in self.grids:
                self.grids[b].load(sim.raster[b])
            else:
                self.grids[b] = GridAStar(sim.raster[b])
            self.site_cells[b] = self.cells(sim, sim.sites[b])
            self.loaded.add(b)
        return self.grids[b]

    @staticmethod
    def cells(sim, xy) -> list[tuple[int, int]]:
        """The grid cells (row, col) of points (n x 2, km)."""
        rows, cols = sim.raster.shape[1:]
        rc = (np.asarray(xy, float)[:, ::-1] / sim.params[C.P_CELL_KM]).astype(np.int64)
        return list(map(tuple, np.minimum(np.maximum(rc, 0), [rows - 1, cols - 1]).tolist()))

    def leg_km(self, sim, b, a: tuple, z: tuple) -> float:
        """Length of the shortest grid route between two cells (inf: none), searched once per episode."""
        key = (b, min(a, z), max(a, z))  # routes are symmetric: moves and costs are the same both ways
        if key not in self.legs:
            cost = self.grid(sim, b).cost(a, z)
            self.legs[key] = np.inf if cost < 0 else cost / SIDE * sim.params[C.P_CELL_KM]
        return self.legs[key]

    @staticmethod
    def octile_km(sim, a: tuple, z: tuple) -> float:
        """The grid route's length with no obstacle in the way: a lower bound on any route."""
        return octile(*a, *z) / SIDE * sim.params[C.P_CELL_KM]

    # ------------------------------------------------------------------ decisions
    def decide(self, sim, b) -> None:
        super().decide(sim, b)  # Greedy's assignment
        self.route_km[b] = np.full(sim.n_uav, np.inf)
        self.route_source[b] = np.full(sim.n_uav, -1)
        assigned = np.flatnonzero(self.assignment[b] >= 0)
        if assigned.size:
            self.grid(sim, b)
            site_cells = self.site_cells[b]
            usable = np.flatnonzero(sim.sf[b, :, 2] >= sim.params[C.P_Q_THRESH]).tolist()
            for i in assigned:
                self._plan(sim, b, i, site_cells, usable)

    def _origin(self, sim, b, i, site_cells) -> tuple[tuple[int, int], bool]:
        """The cell where UAV i next acts, and whether it will be at a water source there."""
        ui = sim.ui[b, i]
        if ui[C.TASK] >= 0 and not ui[C.DONE]:
            if ui[C.TASK] == C.GOTO_WATER:
                return site_cells[sim.n_bases + ui[C.TARGET]], True
            if ui[C.TASK] == C.GOTO_HOTSPOT:
                return site_cells[sim.n_bases + sim.n_sources + ui[C.TARGET]], False
            if ui[C.TASK] == C.RETURN:
                return site_cells[ui[C.HOME]], False
        return self.cells(sim, sim.uf[b, i:i + 1, :2])[0], bool(ui[C.AT_SOURCE] >= 0)

    def _plan(self, sim, b, i, site_cells, usable) -> None:
        """Grid route (position) -> (water) -> hotspot -> base, replanned every minute."""
        origin, at_source = self._origin(sim, b, i, site_cells)
        src0, hot = sim.n_bases, site_cells[sim.n_bases + sim.n_sources + self.assignment[b, i]]
        back = self.leg_km(sim, b, hot, site_cells[sim.ui[b, i, C.HOME]])
        if sim.uf[b, i, C.WATER] > 0 or at_source:  # water aboard, or scooped where it arrives
            self.route_km[b][i] = self.leg_km(sim, b, origin, hot) + back
            return
        bound = {}
        for s in usable:
            src = site_cells[src0 + s]
            known = self.legs.get((b, min(src, hot), max(src, hot)))
            bound[s] = self.octile_km(sim, origin, src) + (self.octile_km(sim, src, hot) if known is None else known)
        best, best_s = np.inf, -1
        for s in sorted(bound, key=bound.get):
            if bound[s] >= best:
                break  # no untried source can do better
            src = site_cells[src0 + s]
            d = self.leg_km(sim, b, origin, src) + self.leg_km(sim, b, src, hot)
            if d < best:
                best, best_s = d, s
        self.route_km[b][i] = best + back
        self.route_source[b][i] = best_s

    def nearest_source(self, sim, b, i) -> int:
        s = int(self.route_source[b][i]) if b in self.route_source else -1
        return s if s >= 0 else super().nearest_source(sim, b, i)

    def execute(self, sim, b, i, t, tmp):
        k = int(self.assignment[b, i])
        ui = sim.ui[b]
        if k >= 0 and b in self.route_km and not ui[i, C.AT_BASE] and (ui[i, C.TASK] < 0 or ui[i, C.DONE]):
            spend = sim.uf[b, i, C.FUEL] - sim.params[C.P_RESERVE]
            if sim.params[C.P_FUEL_PER_KM] * self.route_km[b][i] > spend and sim.ui[b, i, C.AT_HOT] != k:
                self.assignment[b, i] = -1  # back to the pool for the next minute
                return C.RETURN, 0  # the planned route would break the reserve: refuel first
        return super().execute(sim, b, i, t, tmp)
