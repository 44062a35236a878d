"""The `reference` policy: a plain rule per UAV so the simulator runs end to end.

Each step, for every operational UAV that is not in the middle of a useful macro-action:
  - at a hotspot with water: drop;
  - with water: fly to the nearest active hotspot no other UAV holds, if the sortie fuel rule
    allows it (else return to base; if every hotspot is held, wait where it is);
  - at a usable source with a tank not full: scoop;
  - empty: fly to the nearest usable source from which some active hotspot and then home are still
    affordable; if none, return to base.
With no active hotspot left, every UAV returns to base. It is not one of the paper's baselines.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim_node import core as C


@njit(cache=True)
def _reference_kernel(prm, uf, ui, hf, hi, sf, ei, geo, n_uav, n_src, n_hot, out):
    site_dist = geo.site_dist
    tmp = np.zeros((geo.gdist.shape[1] + 2, 2))
    # a holding slot lies up to the ring radius off its site: the simulator's sortie rule counts
    # it there and back (core.check_command), so these pre-checks do too
    src_ring = 2.0 * prm[C.P_SRC_RING_KM]
    hot_ring = 2.0 * prm[C.P_HOT_RING_KM]
    for b in range(uf.shape[0]):
        n_bases = ei[b, C.N_BASES]
        hot0 = n_bases + n_src  # site index of hotspot 0
        out[b, :, 0] = C.CONTINUE
        out[b, :, 1] = 0
        if ei[b, C.ENV_DONE] != 0:
            continue
        held = np.zeros(n_hot, np.int64)
        for j in range(n_uav):
            if ui[b, j, C.TASK] == C.GOTO_HOTSPOT:
                held[ui[b, j, C.TARGET]] += 1
        any_active = False
        for k in range(n_hot):
            if hi[b, k, C.PRESENT] != 0 and hf[b, k, C.INTENSITY] > prm[C.P_I_SAFE]:
                any_active = True
        for i in range(n_uav):
            if ui[b, i, C.FAILED] != 0:
                continue
            x, y = uf[b, i, C.UX], uf[b, i, C.UY]
            home = ui[b, i, C.HOME]
            task = ui[b, i, C.TASK]
            running = task >= 0 and ui[b, i, C.DONE] == 0
            water = uf[b, i, C.WATER]
            spend = uf[b, i, C.FUEL] - prm[C.P_RESERVE]
            if not any_active:
                if ui[b, i, C.AT_BASE] == 0 and not running:
                    out[b, i, 0] = C.RETURN
                continue
            if running and task != C.GOTO_HOTSPOT and task != C.DROP:
                continue  # flying to water, scooping or returning: let it finish
            if running and task == C.GOTO_HOTSPOT:
                k = ui[b, i, C.TARGET]
                if hf[b, k, C.INTENSITY] > prm[C.P_I_SAFE]:
                    continue
                held[k] -= 1  # its target went out; choose again below
            if ui[b, i, C.AT_HOT] >= 0 and water > 0.0:
                out[b, i, 0] = C.DROP
                continue
            if water >= prm[C.P_WATER_CAP] or (water > 0.0 and ui[b, i, C.AT_SOURCE] < 0):
                best, best_d = -1, math.inf
                for k in range(n_hot):
                    if hi[b, k, C.PRESENT] == 0 or hf[b, k, C.INTENSITY] <= prm[C.P_I_SAFE]:
                        continue
                    if held[k] >= C.hotspot_limit(b, k, prm, hf):
                        continue
                    d = math.hypot(hf[b, k, C.HX] - x, hf[b, k, C.HY] - y)
                    if d < best_d:
                        length, n = C.plan(b, i, hot0 + k, uf, ui, ei, geo, tmp)
                        if prm[C.P_FUEL_PER_KM] * (length + hot_ring + site_dist[b, hot0 + k, home]) <= spend:
                            best, best_d = k, d
                if best >= 0:
                    out[b, i, 0] = C.GOTO_HOTSPOT
                    out[b, i, 1] = best
                    held[best] += 1
                elif _no_hotspot_affordable(b, i, home, hot0, spend, prm, uf, ui, hf, hi, ei, geo,
                                            tmp, n_hot):
                    out[b, i, 0] = C.RETURN
                continue  # every reachable hotspot is held: wait here
            s = ui[b, i, C.AT_SOURCE]
            if s >= 0 and sf[b, s, 2] >= prm[C.P_Q_THRESH]:
                out[b, i, 0] = C.SCOOP
                continue
            best, best_d = -1, math.inf
            for s in range(n_src):
                if sf[b, s, 2] < prm[C.P_Q_THRESH]:
                    continue
                d = math.hypot(sf[b, s, 0] - x, sf[b, s, 1] - y)
                if d >= best_d:
                    continue
                length, n = C.plan(b, i, n_bases + s, uf, ui, ei, geo, tmp)
                cheapest = math.inf  # the cheapest way on from s: some active hotspot, then home
                for k in range(n_hot):
                    if hi[b, k, C.PRESENT] != 0 and hf[b, k, C.INTENSITY] > prm[C.P_I_SAFE]:
                        cheapest = min(cheapest, site_dist[b, n_bases + s, hot0 + k]
                                       + site_dist[b, hot0 + k, home])
                if prm[C.P_FUEL_PER_KM] * (length + src_ring + cheapest + hot_ring) <= spend:
                    best, best_d = s, d
            if best >= 0:
                out[b, i, 0] = C.GOTO_WATER
                out[b, i, 1] = best
            elif ui[b, i, C.AT_BASE] == 0:
                out[b, i, 0] = C.RETURN


@njit(cache=True)
def _no_hotspot_affordable(b, i, home, hot0, spend, prm, uf, ui, hf, hi, ei, geo, tmp, n_hot):
    for k in range(n_hot):
        if hi[b, k, C.PRESENT] == 0 or hf[b, k, C.INTENSITY] <= prm[C.P_I_SAFE]:
            continue
        length, n = C.plan(b, i, hot0 + k, uf, ui, ei, geo, tmp)
        if prm[C.P_FUEL_PER_KM] * (length + 2.0 * prm[C.P_HOT_RING_KM] + geo.site_dist[b, hot0 + k, home]) <= spend:
            return False
    return True


class ReferencePolicy:
    """Callable on a FireFightSim: returns the (B, N, 2) commands for its next step."""

    name = "reference"
    flight_mode = "planned"

    def __call__(self, sim: C.FireFightSim) -> np.ndarray:
        out = np.empty((sim.batch_size, sim.n_uav, 2), np.int64)
        _reference_kernel(sim.params, sim.uf, sim.ui, sim.hf, sim.hi, sim.sf, sim.ei, sim.geo,
                          sim.n_uav, sim.n_sources, sim.n_hotspots, out)
        return out
