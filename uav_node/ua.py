"""The UAV Agent (UA, paper §3.2.3): observation, action masks, decoding, reward, scripted rule.

Observation, 3 + 8 + 4*S_u + 3*J = 29 floats at benchmark capacities (positions relative to the UAV,
in map sides; docs/spaces.md):
  BA command (3):   has a task, task hotspot dx, dy
  own state (8):    x, y, fuel / F_max, water / C_max, status / 8, at a source, at the task hotspot,
                    straight distance home
  per source (4):   dx, dy, quality, is the current flight target   (S_u nearest, by distance)
  per neighbour (3): dx, dy, status / 8                              (J nearest other UAVs)
Heads: a 5-way macro-action head (goto_water, scoop, goto_hotspot, drop, return) and a source head
of `ua_source_head` slots of which the S_u observed are selectable; the source head counts only
with goto_water (paper §4.1). Masks come from `core.check_command` on the UA's view, so a masked-in
action is never refused. A failed UAV has nothing to choose: its action is null (continue).

Flat MAPPO's UAV (paper §5.3) sees the same 29 (its "task" is its current hotspot target, having no
BA) + 4 features of `flat_hotspots` global hotspot slots + 3 of `flat_sources` source slots = 84;
its second head picks a hotspot slot (of the first `flat_hotspot_head`) with goto_hotspot, a source
slot otherwise.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from base_node.ba import hotspot_order  # the paper's slot order, shared by every level
from sim_node import core as C

MACROS = (C.GOTO_WATER, C.SCOOP, C.GOTO_HOTSPOT, C.DROP, C.RETURN)  # head index -> sim command
MACRO_HEAD = np.array([MACROS.index(k) for k in range(5)])          # sim command -> head index
N_MACRO = 5
OWN = 8


@njit(cache=True)
def _nearest(xs, ys, skip, x, y, out_idx):
    """Indices of the len(out_idx) points nearest to (x, y), except `skip` (ties by index), -1
    padded. Selection by repeated scans: out_idx holds at most a handful."""
    n = xs.shape[0]
    for s in range(out_idx.shape[0]):
        best = -1
        best_d = math.inf
        for k in range(n):
            if k == skip:
                continue
            taken = False
            for r in range(s):
                if out_idx[r] == k:
                    taken = True
            if taken:
                continue
            d = (xs[k] - x) ** 2 + (ys[k] - y) ** 2
            if d < best_d:
                best_d = d
                best = k
        out_idx[s] = best


@njit(cache=True)
def ua_features(i, task, prm, uf, ui, hf, hi, sf, ei, geo, tmp, n_uav, n_src, n_hot, side,
                n_sources_obs, n_neigh, obs, mask, src_slot):
    """UA i's observation into obs (29), mask into mask (5 + the source head's slots), slot -> source id."""
    b = 0
    obs[:] = 0.0
    mask[:] = False
    x = uf[b, i, C.UX]
    y = uf[b, i, C.UY]
    home_site = ui[b, i, C.HOME]
    sites = geo[6]
    # BA command
    if task >= 0 and hi[b, task, C.PRESENT] != 0:
        obs[0] = 1.0
        obs[1] = (hf[b, task, C.HX] - x) / side
        obs[2] = (hf[b, task, C.HY] - y) / side
    # own state
    o = 3
    obs[o + 0] = x / side
    obs[o + 1] = y / side
    obs[o + 2] = uf[b, i, C.FUEL] / prm[C.P_FUEL_CAP]
    obs[o + 3] = uf[b, i, C.WATER] / prm[C.P_WATER_CAP]
    obs[o + 4] = ui[b, i, C.STATUS] / 8.0
    obs[o + 5] = 1.0 if ui[b, i, C.AT_SOURCE] >= 0 else 0.0
    obs[o + 6] = 1.0 if (task >= 0 and ui[b, i, C.AT_HOT] == task) else 0.0
    obs[o + 7] = math.hypot(sites[b, home_site, 0] - x, sites[b, home_site, 1] - y) / side
    # sources, nearest first
    o = 3 + OWN
    _nearest(sf[b, :, 0], sf[b, :, 1], -1, x, y, src_slot)
    flying_to = ui[b, i, C.TARGET] if (ui[b, i, C.TASK] == C.GOTO_WATER and ui[b, i, C.DONE] == 0) else -1
    for s in range(n_sources_obs):
        k = src_slot[s]
        if k < 0:
            continue
        obs[o + 4 * s + 0] = (sf[b, k, 0] - x) / side
        obs[o + 4 * s + 1] = (sf[b, k, 1] - y) / side
        obs[o + 4 * s + 2] = sf[b, k, 2]
        obs[o + 4 * s + 3] = 1.0 if k == flying_to else 0.0
    # neighbours, nearest first
    o = 3 + OWN + 4 * n_sources_obs
    near = np.empty(n_neigh, np.int64)
    _nearest(uf[b, :, C.UX], uf[b, :, C.UY], i, x, y, near)
    for s in range(n_neigh):
        j = near[s]
        if j < 0:
            continue
        obs[o + 3 * s + 0] = (uf[b, j, C.UX] - x) / side
        obs[o + 3 * s + 1] = (uf[b, j, C.UY] - y) / side
        obs[o + 3 * s + 2] = ui[b, j, C.STATUS] / 8.0
    # masks: exactly what the simulator would accept now
    if ui[b, i, C.FAILED] == 0 and not C.interruptible(b, i, prm, ui, hf):
        # busy: only continuing the running macro-action is accepted (check_command's own rule)
        running = ui[b, i, C.TASK]
        if running == C.GOTO_WATER:
            for s in range(n_sources_obs):
                if src_slot[s] == ui[b, i, C.TARGET]:
                    mask[N_MACRO + s] = True
                    mask[0] = True
        elif running == C.GOTO_HOTSPOT:
            mask[2] = task == ui[b, i, C.TARGET]
        else:
            mask[MACRO_HEAD[running]] = True
        return
    for s in range(n_sources_obs):
        k = src_slot[s]
        if k >= 0 and C.check_command(b, i, C.GOTO_WATER, k, prm, uf, ui, hf, hi, sf, ei, geo, tmp,
                                      n_uav, n_src, n_hot)[0] == C.ACCEPTED:
            mask[N_MACRO + s] = True
            mask[0] = True
    mask[1] = C.check_command(b, i, C.SCOOP, 0, prm, uf, ui, hf, hi, sf, ei, geo, tmp, n_uav, n_src,
                              n_hot)[0] == C.ACCEPTED
    if task >= 0:
        mask[2] = C.check_command(b, i, C.GOTO_HOTSPOT, task, prm, uf, ui, hf, hi, sf, ei, geo, tmp,
                                  n_uav, n_src, n_hot)[0] == C.ACCEPTED
    mask[3] = C.check_command(b, i, C.DROP, 0, prm, uf, ui, hf, hi, sf, ei, geo, tmp, n_uav, n_src,
                              n_hot)[0] == C.ACCEPTED
    mask[4] = C.check_command(b, i, C.RETURN, 0, prm, uf, ui, hf, hi, sf, ei, geo, tmp, n_uav, n_src,
                              n_hot)[0] == C.ACCEPTED


@njit(cache=True)
def ua_features_all(tasks, prm, uf, ui, hf, hi, sf, ei, geo, n_uav, n_src, n_hot, side,
                    n_sources_obs, n_neigh, obs, mask, src_slot):
    """Every UA's observation in one call (the in-process runner; a UAV node calls ua_features)."""
    tmp = np.zeros((geo[4].shape[1] + 2, 2))
    for i in range(n_uav):
        ua_features(i, tasks[i], prm, uf, ui, hf, hi, sf, ei, geo, tmp, n_uav, n_src, n_hot, side,
                    n_sources_obs, n_neigh, obs[i], mask[i], src_slot[i])


def decode(macro: int, source_slot: int, task: int, src_slot: np.ndarray) -> tuple[int, int]:
    """Head choices -> the simulator command (kind, target). macro -1 is the null action."""
    if macro == -1:
        return C.CONTINUE, 0
    if not 0 <= macro < N_MACRO:
        raise ValueError(f"UA action: macro-action {macro} is not one of 0..{N_MACRO - 1}")
    kind = MACROS[macro]
    if kind == C.GOTO_WATER:
        if not 0 <= source_slot < len(src_slot) or src_slot[source_slot] < 0:
            raise ValueError(f"UA action: source slot {source_slot} is not an observed source")
        return kind, int(src_slot[source_slot])
    if kind == C.GOTO_HOTSPOT:
        return kind, int(task)
    return kind, 0


def scripted_logits(obs: np.ndarray, mask: np.ndarray, n_sources_obs: int) -> np.ndarray:
    """The reference behaviour, from the observation and mask alone (batch-first)."""
    logits = np.full(mask.shape, -1e9, np.float32)
    for r in range(obs.shape[0]):
        macro, src = _scripted_one(obs[r], mask[r], n_sources_obs)
        if macro >= 0:
            logits[r, macro] = 0.0
            logits[r, N_MACRO + src] = 0.0
    return logits


def _scripted_one(o, m, n_src):
    has_task, tdx, tdy = o[0] > 0, o[1], o[2]
    water, status, at_source, at_task = o[3 + 3], round(o[3 + 4] * 8), o[3 + 5] > 0, o[3 + 6] > 0
    src = o[3 + OWN: 3 + OWN + 4 * n_src].reshape(n_src, 4)
    src_ok = m[N_MACRO:N_MACRO + n_src]
    if not m[:N_MACRO].any():
        return -1, 0
    if status in (C.ST_TO_WATER, C.ST_SCOOPING, C.ST_RETURNING, C.ST_TO_HOTSPOT):  # keep at it
        if status == C.ST_TO_WATER:
            cur = np.flatnonzero(src[:, 3] > 0)
            if cur.size and src_ok[cur[0]]:
                return 0, int(cur[0])
        for macro, st in ((1, C.ST_SCOOPING), (4, C.ST_RETURNING), (2, C.ST_TO_HOTSPOT)):
            if status == st and m[macro]:
                return macro, 0
    if at_task and m[3]:
        return 3, 0
    if water > 0 and m[2]:
        return 2, 0
    if at_source and m[1]:
        return 1, 0  # top up while at the lake, task or not: the next task needs water
    if water <= 0 and m[0]:
        # to the lake that makes the shortest way on to the task (or just the nearest one)
        cost = np.hypot(src[:, 0], src[:, 1])
        if has_task:
            cost = cost + np.hypot(tdx - src[:, 0], tdy - src[:, 1])
        cost[~src_ok] = np.inf
        return 0, int(np.argmin(cost))
    if has_task and water > 0 and not m[2] and m[4]:
        return 4, 0  # loaded but the task is out of reach (fuel): refuel at home, then go
    if at_source and water > 0 and m[0]:
        near = np.flatnonzero(np.isclose(np.hypot(src[:, 0], src[:, 1]), 0.0) & src_ok)
        if near.size:
            return 0, int(near[0])  # loaded and waiting for a (free) task: hold at the lake
    return 4, 0  # nothing useful to do: go home (standby at base)


def reward(cfg, drop_on_task: bool, scooped: bool, fuel_kg: float, airborne: bool, dt_s: float,
           low_fuel: bool, nofly_entries: int, progress_km: float) -> float:
    """Paper §3.5 UA reward for one step, times `scale` (levels.yaml rewards.ua)."""
    r = 0.0
    if drop_on_task:
        r += cfg.drop
    if scooped:
        r += cfg.scoop
    if airborne:
        r -= cfg.fuel_per_kg * fuel_kg + cfg.time_per_s * dt_s
    if nofly_entries > 0:
        r += cfg.nofly  # the larger penalty only
    elif low_fuel:
        r += cfg.low_fuel
    r += cfg.progress_per_km * progress_km
    return r * cfg.scale


@njit(cache=True)
def flat_features(i, prm, uf, ui, hf, hi, sf, ei, geo, tmp, n_uav, n_src, n_hot, side, i_norm,
                  n_sources_obs, n_neigh, source_head, n_flat_hot, n_flat_src, hot_head, obs, mask,
                  src_slot, hot_slot, glob_src_slot):
    """Flat MAPPO UAV i (paper §5.3): the UA's 29 (its 'task' is its current hotspot target) +
    `n_flat_hot` hotspot slots x 4 + `n_flat_src` source slots x 3. Mask: macro (5), then the
    second head read as a source slot (`source_head`), then as a hotspot slot (`hot_head`)."""
    b = 0
    task = ui[b, i, C.TARGET] if ui[b, i, C.TASK] == C.GOTO_HOTSPOT else -1
    d_ua = 3 + OWN + 4 * n_sources_obs + 3 * n_neigh
    ua_mask = np.zeros(N_MACRO + source_head, np.bool_)
    ua_features(i, task, prm, uf, ui, hf, hi, sf, ei, geo, tmp, n_uav, n_src, n_hot, side,
                n_sources_obs, n_neigh, obs[:d_ua], ua_mask, src_slot)
    obs[d_ua:] = 0.0
    mask[:] = False
    x = uf[b, i, C.UX]
    y = uf[b, i, C.UY]
    # global hotspots: active, by priority and intensity, then distance from this UAV
    ids = np.empty(n_hot, np.int64)
    pr = np.zeros(n_hot)
    inten = np.zeros(n_hot)
    dist = np.zeros(n_hot)
    n = 0
    for k in range(n_hot):
        if hi[b, k, C.PRESENT] != 0 and hf[b, k, C.INTENSITY] > prm[C.P_I_SAFE]:
            ids[n] = k
            n += 1
            pr[k] = hi[b, k, C.PRIORITY]
            inten[k] = hf[b, k, C.INTENSITY]
            dist[k] = math.hypot(hf[b, k, C.HX] - x, hf[b, k, C.HY] - y)
    ids = ids[:n]
    hotspot_order(ids, pr, inten, dist)
    hot_slot[:] = -1
    o = d_ua
    for s in range(min(n, n_flat_hot)):
        k = ids[s]
        hot_slot[s] = k
        obs[o + 4 * s + 0] = (hf[b, k, C.HX] - x) / side
        obs[o + 4 * s + 1] = (hf[b, k, C.HY] - y) / side
        obs[o + 4 * s + 2] = hf[b, k, C.INTENSITY] / i_norm
        obs[o + 4 * s + 3] = hi[b, k, C.PRIORITY] / 10.0
    o = d_ua + 4 * n_flat_hot
    _nearest(sf[b, :, 0], sf[b, :, 1], -1, x, y, glob_src_slot)
    for s in range(n_flat_src):
        k = glob_src_slot[s]
        if k < 0:
            continue
        obs[o + 3 * s + 0] = (sf[b, k, 0] - x) / side
        obs[o + 3 * s + 1] = (sf[b, k, 1] - y) / side
        obs[o + 3 * s + 2] = sf[b, k, 2]
    # masks from the simulator's own feasibility
    for s in range(min(n_flat_src, source_head)):
        k = glob_src_slot[s]
        if k >= 0 and C.check_command(b, i, C.GOTO_WATER, k, prm, uf, ui, hf, hi, sf, ei, geo, tmp,
                                      n_uav, n_src, n_hot)[0] == C.ACCEPTED:
            mask[N_MACRO + s] = True
            mask[0] = True
    mask[1] = ua_mask[1]
    for s in range(min(n, hot_head)):
        if C.check_command(b, i, C.GOTO_HOTSPOT, hot_slot[s], prm, uf, ui, hf, hi, sf, ei, geo, tmp,
                           n_uav, n_src, n_hot)[0] == C.ACCEPTED:
            mask[N_MACRO + source_head + s] = True
            mask[2] = True
    mask[3] = ua_mask[3]
    mask[4] = ua_mask[4]

