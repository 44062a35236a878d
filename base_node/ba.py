"""The Base Agent (BA, paper §3.2.2): one per base. Observation, heads, null action, reward, rule.

Observation, 4*K_j + 5*N_j + 3*S_j + 3 = 78 floats at benchmark capacities (positions relative to the
base, in map sides; docs/spaces.md):
  per assigned hotspot (4): dx, dy, intensity / I_norm, priority / 10
        (the CCA's hotspots for this base, active; descending priority and intensity, then distance)
  per managed UAV (5):      dx, dy, fuel / F_max, water / C_max, status / STATUS_MAX
        (available first, then more fuel, then nearer)
  per local source (3):     dx, dy, quality                      (nearest first)
  base status (3):          available UAVs / N_j, pending hotspots / K_j, mission time / limit
Heads: a UAV head (N_j) and a hotspot head (K_j): "assign this available UAV to this pending
hotspot". Available = operational with no task; pending = assigned here, active, and held by fewer
UAVs (tasked with it here, or flying to it) than it may take (`core.hotspot_limit`: one, unless
relaxed by intensity). With no available UAV or no pending hotspot the action is null, taken without sampling
(paper §3.2.2), and the BA reports the hotspots it cannot serve to the CCA (paper §3.3.1).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from firefight.levels.slots import hotspot_order
from sim_node import core as C

# observation layout: per hotspot slot, per UAV slot, per source slot, then the base status
HOT_W, UAV_W, SRC_W, STATUS_W = 4, 5, 3, 3
UAV_DX, UAV_DY, UAV_FUEL, UAV_WATER, UAV_STATUS = range(UAV_W)
SRC_DX, SRC_DY, SRC_Q = range(SRC_W)


def offsets(n_hot_obs: int, n_uav_obs: int, n_src_obs: int) -> tuple[int, int, int, int]:
    """Where the hotspot, UAV, source and base-status groups start in the observation."""
    uav = HOT_W * n_hot_obs
    src = uav + UAV_W * n_uav_obs
    return 0, uav, src, src + SRC_W * n_src_obs


@njit(cache=True)
def end_tasks(b, j, assigned, tasks, task_drops, prm, ui, hf, hi, n_uav):
    """BA j's tasks that are over, cleared in `tasks` (its own record, by UAV id). A task is one
    sortie: it ends with that UAV's drop (its drop count rose past `task_drops`), when the hotspot
    is out, when the CCA moved the hotspot to another base before the UAV set off, or on a failure."""
    for i in range(n_uav):
        k = tasks[i]
        if ui[b, i, C.HOME] != j or k < 0:
            continue
        out = hi[b, k, C.PRESENT] == 0 or hf[b, k, C.INTENSITY] <= prm[C.P_I_SAFE]
        dropped = ui[b, i, C.UAV_DROPS] > task_drops[i]
        on_its_way = ui[b, i, C.TASK] == C.GOTO_HOTSPOT and ui[b, i, C.TARGET] == k
        moved = assigned[k] != j and not on_its_way
        if out or dropped or moved or ui[b, i, C.FAILED] != 0:
            tasks[i] = -1


@njit(cache=True)
def ba_features(b, j, assigned, tasks, prm, uf, ui, hf, hi, sf, sites, n_uav, n_src, n_hot, side,
                i_norm, t_frac, n_hot_obs, n_uav_obs, n_src_obs, obs, mask, uav_slot, hot_slot,
                pending):
    """BA j's observation into obs, mask into mask (N_j + K_j), slot -> UAV id / hotspot id, and
    which hotspot slots are pending (kept even when the action is null: they are reported).

    `assigned[k]` is the CCA's base for hotspot k (-1 none); `tasks[i]` the hotspot UAV i is tasked
    with (-1 none). Returns (available UAVs, pending hotspots)."""
    obs[:] = 0.0
    mask[:] = False
    uav_slot[:] = -1
    hot_slot[:] = -1
    pending[:] = False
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
    holders = np.zeros(n_hot)  # UAVs holding each hotspot: tasked with it here, or flying to it
    for i in range(n_uav):
        mine = ui[b, i, C.HOME] == j and tasks[i] >= 0
        if mine:
            holders[tasks[i]] += 1
        if ui[b, i, C.TASK] == C.GOTO_HOTSPOT and not (mine and tasks[i] == ui[b, i, C.TARGET]):
            holders[ui[b, i, C.TARGET]] += 1
    n_pending = 0
    for s in range(min(n, n_hot_obs)):
        k = ids[s]
        hot_slot[s] = k
        obs[HOT_W * s + 0] = (hf[b, k, C.HX] - bx) / side
        obs[HOT_W * s + 1] = (hf[b, k, C.HY] - by) / side
        obs[HOT_W * s + 2] = hf[b, k, C.INTENSITY] / i_norm
        obs[HOT_W * s + 3] = hi[b, k, C.PRIORITY] / 10.0
        if holders[k] < C.hotspot_limit(b, k, prm, hf):  # room for another UAV (paper §2.4)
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
    o = HOT_W * n_hot_obs
    n_avail = 0
    for s in range(min(m, n_uav_obs)):
        i = mine[s]
        uav_slot[s] = i
        obs[o + UAV_W * s + UAV_DX] = (uf[b, i, C.UX] - bx) / side
        obs[o + UAV_W * s + UAV_DY] = (uf[b, i, C.UY] - by) / side
        obs[o + UAV_W * s + UAV_FUEL] = uf[b, i, C.FUEL] / prm[C.P_FUEL_CAP]
        obs[o + UAV_W * s + UAV_WATER] = uf[b, i, C.WATER] / prm[C.P_WATER_CAP]
        obs[o + UAV_W * s + UAV_STATUS] = ui[b, i, C.STATUS] / C.STATUS_MAX
        if key_avail[i] > 0:
            mask[s] = True
            n_avail += 1
    # local sources, nearest to the base first
    o = HOT_W * n_hot_obs + UAV_W * n_uav_obs
    src = np.arange(n_src)
    sd = np.zeros(n_src)
    for s in range(n_src):
        sd[s] = np.hypot(sf[b, s, 0] - bx, sf[b, s, 1] - by)
    order = src[np.argsort(sd, kind="mergesort")]
    for s in range(min(n_src, n_src_obs)):
        k = order[s]
        obs[o + SRC_W * s + SRC_DX] = (sf[b, k, 0] - bx) / side
        obs[o + SRC_W * s + SRC_DY] = (sf[b, k, 1] - by) / side
        obs[o + SRC_W * s + SRC_Q] = sf[b, k, 2]
    o = HOT_W * n_hot_obs + UAV_W * n_uav_obs + SRC_W * n_src_obs
    obs[o + 0] = n_avail / n_uav_obs
    obs[o + 1] = n_pending / n_hot_obs
    obs[o + 2] = t_frac
    if n_avail == 0 or n_pending == 0:
        mask[:] = False  # null action
    return n_avail, n_pending


@njit(cache=True)
def ba_features_rows(envs, bases, assigned, tasks, prm, uf, ui, hf, hi, sf, sites, n_uav, n_src, n_hot,
                     side, i_norm, t_frac, n_hot_obs, n_uav_obs, n_src_obs, obs, mask, uav_slot,
                     hot_slot, pending, counts):
    """ba_features for many (environment, base) rows in one call (the batched path); `assigned`
    and `tasks` are per environment, `t_frac` per environment."""
    for r in range(envs.shape[0]):
        b, j = envs[r], bases[r]
        counts[r, 0], counts[r, 1] = ba_features(b, j, assigned[b], tasks[b], prm, uf, ui, hf, hi, sf,
                                                 sites, n_uav, n_src, n_hot, side, i_norm, t_frac[b],
                                                 n_hot_obs, n_uav_obs, n_src_obs, obs[r], mask[r],
                                                 uav_slot[r], hot_slot[r], pending[r])


def scripted_logits(obs: np.ndarray, mask: np.ndarray, n_uav_obs: int) -> np.ndarray:
    """The available UAV that can drop soonest on the first pending hotspot (slot order puts the
    most urgent first): straight there if it carries water, else by way of the best lake."""
    logits = np.full(mask.shape, -1e9, np.float32)
    n_hot_obs = mask.shape[1] - n_uav_obs
    n_src_obs = (obs.shape[1] - HOT_W * n_hot_obs - UAV_W * n_uav_obs - STATUS_W) // SRC_W
    _, o_uav, o_src, _ = offsets(n_hot_obs, n_uav_obs, n_src_obs)
    for r in range(obs.shape[0]):
        hot = np.flatnonzero(mask[r, n_uav_obs:])
        uav = np.flatnonzero(mask[r, :n_uav_obs])
        if hot.size == 0 or uav.size == 0:
            continue
        h = hot[:1]
        u = obs[r, o_uav:o_src].reshape(n_uav_obs, UAV_W)[uav]
        src = obs[r, o_src:o_src + SRC_W * n_src_obs].reshape(n_src_obs, SRC_W)
        cost = drop_distances(u, src, obs[r, HOT_W * h], obs[r, HOT_W * h + 1])
        logits[r, uav[np.argmin(cost[:, 0])]] = 0.0
        logits[r, n_uav_obs + h[0]] = 0.0
    return logits


def drop_distances(u: np.ndarray, src: np.ndarray, hx: np.ndarray, hy: np.ndarray) -> np.ndarray:
    """(UAVs, hotspots) distance each UAV (rows of the UAV group) flies to drop on each hotspot
    (relative positions hx, hy): straight there if it carries water, else by way of the best lake
    of the source group's rows `src` (padded slots, quality 0, skipped); inf with no lake."""
    src = src[src[:, SRC_Q] > 0]
    direct = np.hypot(u[:, UAV_DX, None] - hx, u[:, UAV_DY, None] - hy)
    via = np.full(direct.shape, np.inf)
    if len(src):
        to_src = np.hypot(u[:, UAV_DX, None] - src[:, SRC_DX], u[:, UAV_DY, None] - src[:, SRC_DY])
        on = np.hypot(src[:, SRC_DX, None] - hx, src[:, SRC_DY, None] - hy)
        via = (to_src[:, :, None] + on[None]).min(axis=1)
    return np.where(u[:, UAV_WATER, None] > 0, direct, via)


def reward_weights(cfg) -> np.ndarray:
    """levels.yaml rewards.ba packed for reward_of."""
    return np.array([cfg.alpha, cfg.w_comp, cfg.w_idle, cfg.comp_scale])


@njit(cache=True)
def reward_of(w, r_cca, intensity_drop, idle_uavs):
    """Paper §3.5: alpha * R_CCA + (1 - alpha) * (w_comp * sum dI / comp_scale - w_idle * |idle|)."""
    local = w[1] * intensity_drop / w[3] - w[2] * idle_uavs
    return w[0] * r_cca + (1.0 - w[0]) * local


def reward(cfg, r_cca: float, intensity_drop: float, idle_uavs: int) -> float:
    return reward_of(reward_weights(cfg), r_cca, intensity_drop, idle_uavs)
