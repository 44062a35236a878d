"""The Base Agent (BA, paper §3.2.2): one per base. Observation, heads, null action, reward, rule.

Observation, 4*K_j + 5*N_j + 3*S_j + 3 = 78 floats at benchmark capacities (positions relative to the
base, in map sides; docs/spaces.md):
  per assigned hotspot (4): dx, dy, intensity / I_norm, priority / 10
        (the CCA's hotspots for this base, active; descending priority and intensity, then distance)
  per managed UAV (5):      dx, dy, fuel / F_max, water / C_max, status / 8
        (available first, then more fuel, then nearer)
  per local source (3):     dx, dy, quality                      (nearest first)
  base status (3):          available UAVs / N_j, pending hotspots / K_j, mission time / limit
Heads: a UAV head (N_j) and a hotspot head (K_j): "assign this available UAV to this pending
hotspot". Available = operational with no task; pending = assigned here, active, not tasked to one
of this base's UAVs and no UAV flying to it. With no available UAV or no pending hotspot the action is null, taken without sampling
(paper §3.2.2), and the BA reports the hotspots it cannot serve to the CCA (paper §3.3.1).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sim_node import core as C


@njit(cache=True)
def _less(pa, ia, da, pb, ib, db):
    """Slot order: descending priority, then descending intensity, then ascending distance."""
    if pa != pb:
        return pa > pb
    if ia != ib:
        return ia > ib
    return da < db


@njit(cache=True)
def hotspot_order(ids, priority, intensity, dist):
    """Sort hotspot ids in place by the paper's slot order (insertion sort: at most a few dozen)."""
    for a in range(1, ids.shape[0]):
        k = ids[a]
        c = a - 1
        while c >= 0 and _less(priority[k], intensity[k], dist[k], priority[ids[c]],
                               intensity[ids[c]], dist[ids[c]]):
            ids[c + 1] = ids[c]
            c -= 1
        ids[c + 1] = k


@njit(cache=True)
def ba_features(j, assigned, tasks, prm, uf, ui, hf, hi, sf, geo, n_uav, n_src, n_hot, side,
                i_norm, t_frac, n_hot_obs, n_uav_obs, n_src_obs, obs, mask, uav_slot, hot_slot,
                pending):
    """BA j's observation into obs, mask into mask (N_j + K_j), slot -> UAV id / hotspot id, and
    which hotspot slots are pending (kept even when the action is null: they are reported).

    `assigned[k]` is the CCA's base for hotspot k (-1 none); `tasks[i]` the hotspot UAV i is tasked
    with (-1 none). Returns (available UAVs, pending hotspots)."""
    b = 0
    obs[:] = 0.0
    mask[:] = False
    uav_slot[:] = -1
    hot_slot[:] = -1
    pending[:] = False
    sites = geo[6]
    bx = sites[b, j, 0]
    by = sites[b, j, 1]
    # hotspots this base is in charge of
    dist = np.zeros(n_hot)
    pr = np.zeros(n_hot)
    inten = np.zeros(n_hot)
    ids = np.empty(n_hot, np.int64)
    n = 0
    for k in range(n_hot):
        if assigned[k] == j and hi[b, k, C.PRESENT] != 0 and hf[b, k, C.INTENSITY] > prm[C.P_I_SAFE]:
            ids[n] = k
            n += 1
            dist[k] = np.hypot(hf[b, k, C.HX] - bx, hf[b, k, C.HY] - by)
            pr[k] = hi[b, k, C.PRIORITY]
            inten[k] = hf[b, k, C.INTENSITY]
    ids = ids[:n]
    hotspot_order(ids, pr, inten, dist)
    tasked = np.zeros(n_hot, np.bool_)  # held by one of our tasks, or by any UAV flying to it
    for i in range(n_uav):
        if ui[b, i, C.HOME] == j and tasks[i] >= 0:
            tasked[tasks[i]] = True
        if ui[b, i, C.TASK] == C.GOTO_HOTSPOT:
            tasked[ui[b, i, C.TARGET]] = True
    n_pending = 0
    for s in range(min(n, n_hot_obs)):
        k = ids[s]
        hot_slot[s] = k
        obs[4 * s + 0] = (hf[b, k, C.HX] - bx) / side
        obs[4 * s + 1] = (hf[b, k, C.HY] - by) / side
        obs[4 * s + 2] = hf[b, k, C.INTENSITY] / i_norm
        obs[4 * s + 3] = hi[b, k, C.PRIORITY] / 10.0
        if not tasked[k]:
            mask[n_uav_obs + s] = True
            pending[s] = True
            n_pending += 1
    # the base's UAVs: available first, then fuel, then distance
    mine = np.empty(n_uav, np.int64)
    key_avail = np.zeros(n_uav)
    key_fuel = np.zeros(n_uav)
    key_dist = np.zeros(n_uav)
    m = 0
    for i in range(n_uav):
        if ui[b, i, C.HOME] == j:
            mine[m] = i
            m += 1
            key_avail[i] = 1.0 if (ui[b, i, C.FAILED] == 0 and tasks[i] < 0) else 0.0
            key_fuel[i] = uf[b, i, C.FUEL]
            key_dist[i] = np.hypot(uf[b, i, C.UX] - bx, uf[b, i, C.UY] - by)
    mine = mine[:m]
    hotspot_order(mine, key_avail, key_fuel, key_dist)  # same comparator: desc, desc, asc
    o = 4 * n_hot_obs
    n_avail = 0
    for s in range(min(m, n_uav_obs)):
        i = mine[s]
        uav_slot[s] = i
        obs[o + 5 * s + 0] = (uf[b, i, C.UX] - bx) / side
        obs[o + 5 * s + 1] = (uf[b, i, C.UY] - by) / side
        obs[o + 5 * s + 2] = uf[b, i, C.FUEL] / prm[C.P_FUEL_CAP]
        obs[o + 5 * s + 3] = uf[b, i, C.WATER] / prm[C.P_WATER_CAP]
        obs[o + 5 * s + 4] = ui[b, i, C.STATUS] / 8.0
        if key_avail[i] > 0:
            mask[s] = True
            n_avail += 1
    # local sources, nearest to the base first
    o = 4 * n_hot_obs + 5 * n_uav_obs
    src = np.arange(n_src)
    sd = np.zeros(n_src)
    for s in range(n_src):
        sd[s] = np.hypot(sf[b, s, 0] - bx, sf[b, s, 1] - by)
    order = src[np.argsort(sd, kind="mergesort")]
    for s in range(min(n_src, n_src_obs)):
        k = order[s]
        obs[o + 3 * s + 0] = (sf[b, k, 0] - bx) / side
        obs[o + 3 * s + 1] = (sf[b, k, 1] - by) / side
        obs[o + 3 * s + 2] = sf[b, k, 2]
    o = 4 * n_hot_obs + 5 * n_uav_obs + 3 * n_src_obs
    obs[o + 0] = n_avail / n_uav_obs
    obs[o + 1] = n_pending / n_hot_obs
    obs[o + 2] = t_frac
    if n_avail == 0 or n_pending == 0:
        mask[:] = False  # null action
    return n_avail, n_pending


@njit(cache=True)
def ba_features_all(assigned, tasks, prm, uf, ui, hf, hi, sf, geo, n_bases, n_uav, n_src, n_hot, side,
                    i_norm, t_frac, n_hot_obs, n_uav_obs, n_src_obs, obs, mask, uav_slot, hot_slot, pending,
                    counts):
    """Every BA's observation in one call (the in-process runner; a base node calls ba_features)."""
    for j in range(n_bases):
        counts[j, 0], counts[j, 1] = ba_features(j, assigned, tasks, prm, uf, ui, hf, hi, sf, geo, n_uav,
                                                 n_src, n_hot, side, i_norm, t_frac, n_hot_obs, n_uav_obs,
                                                 n_src_obs, obs[j], mask[j], uav_slot[j], hot_slot[j],
                                                 pending[j])


def scripted_logits(obs: np.ndarray, mask: np.ndarray, n_uav_obs: int) -> np.ndarray:
    """The available UAV that can drop soonest on the first pending hotspot (slot order puts the
    most urgent first): straight there if it carries water, else by way of the best lake."""
    logits = np.full(mask.shape, -1e9, np.float32)
    n_hot_obs = mask.shape[1] - n_uav_obs
    n_src_obs = (obs.shape[1] - 4 * n_hot_obs - 5 * n_uav_obs - 3) // 3
    for r in range(obs.shape[0]):
        hot = np.flatnonzero(mask[r, n_uav_obs:])
        uav = np.flatnonzero(mask[r, :n_uav_obs])
        if hot.size == 0 or uav.size == 0:
            continue
        h = hot[0]
        hx, hy = obs[r, 4 * h], obs[r, 4 * h + 1]
        u = obs[r, 4 * n_hot_obs:4 * n_hot_obs + 5 * n_uav_obs].reshape(n_uav_obs, 5)[uav]
        o = 4 * n_hot_obs + 5 * n_uav_obs
        src = obs[r, o:o + 3 * n_src_obs].reshape(n_src_obs, 3)
        src = src[src[:, 2] > 0]  # padded slots have quality 0
        direct = np.hypot(u[:, 0] - hx, u[:, 1] - hy)
        via = np.full(len(uav), np.inf)
        if len(src):
            via = (np.hypot(u[:, 0, None] - src[None, :, 0], u[:, 1, None] - src[None, :, 1])
                   + np.hypot(src[None, :, 0] - hx, src[None, :, 1] - hy)).min(axis=1)
        cost = np.where(u[:, 3] > 0, direct, via)
        logits[r, uav[np.argmin(cost)]] = 0.0
        logits[r, n_uav_obs + h] = 0.0
    return logits


def reward(cfg, r_cca: float, intensity_drop: float, idle_uavs: int) -> float:
    """Paper §3.5: alpha * R_CCA + (1 - alpha) * (w_comp * sum dI / comp_scale - w_idle * |idle|)."""
    local = cfg.w_comp * intensity_drop / cfg.comp_scale - cfg.w_idle * idle_uavs
    return cfg.alpha * r_cca + (1.0 - cfg.alpha) * local
