"""Greedy (paper §5.3; docs/assumptions.md, 'The baselines'): a rule assignment every minute, direct flight.

Every `decision_steps` (6 = 1 min) the assignment is recalculated: each active hotspot with room
for a UAV (`core.hotspot_limit`) scores `0.7 * I_k / I_max + 0.3 * (1 - d_k / d_max)`, where I_max
is the largest active intensity (so both terms lie in [0, 1] and count; the paper leaves the
normalisation open), d_k the straight distance from the hotspot to its nearest idle UAV and d_max
the map diagonal; in descending score, each hotspot takes its nearest idle UAV. Idle means doing
nothing: on standby at base, or holding with a full tank. Between decisions each assigned UAV runs its sortie: the
nearest usable source from its position, scoop, fly to the hotspot, drop; then it is idle again.
It returns to base when the next leg would break the fuel reserve (the simulator's own rule); an
idle UAV refills at the nearest usable source and waits there for the next minute. Greedy has no
path planner: it flies direct.
"""

from __future__ import annotations

import math
import time

import numpy as np

from sim_node import core as C


class GreedyPolicy:
    name = "greedy"
    flight_mode = "direct"
    decision_steps = 6  # paper §5.3: every 1 min

    def __init__(self):
        self.assignment: np.ndarray | None = None
        self.decision_times: list[float] = []   # seconds per decision, around the planner only
        self.replan_times: list[float] = []     # decisions right after a new-hotspot arrival

    def __call__(self, sim: C.FireFightSim) -> np.ndarray:
        if self.assignment is None or self.assignment.shape != (sim.batch_size, sim.n_uav):
            self.assignment = np.full((sim.batch_size, sim.n_uav), -1, np.int64)
        cmd = sim.idle_commands()
        tmp = np.zeros((sim.wp.shape[2], 2))
        for b in range(sim.batch_size):
            if sim.ei[b, C.ENV_DONE]:
                continue
            t = int(sim.ei[b, C.T])
            if t == 0:
                self.assignment[b] = -1
            if t % self.decision_steps == 0:
                timed_decision(self, sim, b, t)
            for i in range(sim.n_uav):
                cmd[b, i] = self.execute(sim, b, i, t, tmp)
        return cmd

    @staticmethod
    def _arrived(sim, b, t) -> bool:
        """A hotspot appeared within the last decision interval."""
        hi = sim.hi[b]
        return bool(((hi[:, C.APPEAR_STEP] > 0) & (hi[:, C.APPEAR_STEP] > t - 6) & (hi[:, C.APPEAR_STEP] <= t)
                     & (hi[:, C.PRESENT] != 0)).any())

    # ------------------------------------------------------------------ the minute's assignment
    def decide(self, sim: C.FireFightSim, b: int) -> None:
        sc = sim.scenario
        hf, hi, uf, ui = sim.hf[b], sim.hi[b], sim.uf[b], sim.ui[b]
        safe = sc.hotspots.safe_intensity
        active = (hi[:, C.PRESENT] != 0) & (hf[:, C.INTENSITY] > safe)
        a = self.assignment[b]
        a[(a >= 0) & (~active[a] | (ui[:, C.FAILED] != 0))] = -1  # hotspot out or UAV failed: ends
        # idle = doing nothing (the paper's idle ratio): on standby at base, or holding with a full
        # tank; a UAV on its way to refill after a drop is busy (docs/assumptions.md, 'Calibration readings')
        ready = (ui[:, C.AT_BASE] != 0) | (uf[:, C.WATER] >= sim.params[C.P_WATER_CAP])
        idle = np.flatnonzero((a < 0) & (ui[:, C.FAILED] == 0) & ready)
        held = np.bincount(a[a >= 0], minlength=len(active))
        limit = np.array([C.hotspot_limit(b, k, sim.params, sim.hf) for k in range(len(active))])
        free = np.flatnonzero(active & (held < limit))
        if idle.size == 0 or free.size == 0:
            return
        d = np.hypot(hf[free, C.HX][:, None] - uf[idle, C.UX][None], hf[free, C.HY][:, None] - uf[idle, C.UY][None])
        d_max = math.sqrt(2.0) * sc.map.side_km
        i_max = hf[free, C.INTENSITY].max()
        score = 0.7 * hf[free, C.INTENSITY] / i_max + 0.3 * (1.0 - d.min(axis=1) / d_max)
        taken = np.zeros(idle.size, bool)
        for h in np.argsort(-score, kind="stable"):
            if taken.all():
                break
            row = np.where(taken, np.inf, d[h])
            u = int(np.argmin(row))
            taken[u] = True
            a[idle[u]] = free[h]

    # ------------------------------------------------------------------ a sortie, step by step
    def execute(self, sim: C.FireFightSim, b: int, i: int, t: int, tmp) -> tuple[int, int]:
        ui, uf = sim.ui[b], sim.uf[b]
        if ui[i, C.FAILED] or (ui[i, C.TASK] >= 0 and not ui[i, C.DONE] and not C.interruptible(b, i, sim.params, sim.ui, sim.hf)):
            return C.CONTINUE, 0  # failed (flying home) or mid macro-action
        k = int(self.assignment[b, i])
        water = uf[i, C.WATER]
        if k < 0:
            if sim.ei[b, C.N_ACTIVE] == 0:
                return (C.CONTINUE, 0) if ui[i, C.AT_BASE] else (C.RETURN, 0)  # nothing left: home
            if ui[i, C.AT_BASE] or water >= sim.params[C.P_WATER_CAP]:
                return C.CONTINUE, 0  # idle, ready: wait for the next minute's assignment
            if ui[i, C.AT_SOURCE] >= 0:
                return C.SCOOP, 0  # idle after a drop: refill at the nearest lake and wait there
            return self._or_return(sim, b, i, C.GOTO_WATER, self.nearest_source(sim, b, i), tmp)
        if ui[i, C.AT_HOT] == k and water > 0:
            self.assignment[b, i] = -1  # the sortie ends with the drop
            return C.DROP, 0
        if (water > 0 and ui[i, C.AT_SOURCE] < 0) or water >= sim.params[C.P_WATER_CAP]:
            return self._or_return(sim, b, i, C.GOTO_HOTSPOT, k, tmp)
        if ui[i, C.AT_SOURCE] >= 0:
            return C.SCOOP, 0
        s = self.nearest_source(sim, b, i)
        return self._or_return(sim, b, i, C.GOTO_WATER, s, tmp)

    def nearest_source(self, sim, b, i) -> int:
        sf, uf = sim.sf[b], sim.uf[b]
        usable = sf[:, 2] >= sim.params[C.P_Q_THRESH]
        d = np.where(usable, np.hypot(sf[:, 0] - uf[i, C.UX], sf[:, 1] - uf[i, C.UY]), np.inf)
        return int(np.argmin(d))

    def _or_return(self, sim, b, i, kind, target, tmp) -> tuple[int, int]:
        reason = C.check_command(b, i, kind, target, sim.params, sim.uf, sim.ui, sim.hf, sim.hi, sim.sf,
                                 sim.ei, sim.geo, tmp, sim.n_uav, sim.n_sources, sim.n_hotspots)[0]
        if reason == C.ACCEPTED:
            return kind, target
        if reason == C.R_FUEL and not sim.ui[b, i, C.AT_BASE]:
            self.assignment[b, i] = -1  # the hotspot goes back to the pool for the next minute
            return C.RETURN, 0  # the next leg would break the reserve: refuel first
        return C.CONTINUE, 0  # e.g. another UAV still holds the hotspot: wait


def timed_decision(policy, sim: C.FireFightSim, b: int, t: int) -> None:
    """policy.decide(sim, b), its wall time kept in policy.decision_times, and in
    policy.replan_times too when it answers an event or a hotspot that arrived (the latency rows)."""
    t0 = time.perf_counter()
    policy.decide(sim, b)
    dt = time.perf_counter() - t0
    policy.decision_times.append(dt)
    if sim.ei[b, C.EV_STEP + C.EV_NEW] or GreedyPolicy._arrived(sim, b, t):
        policy.replan_times.append(dt)
