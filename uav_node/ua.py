"""The UAV Agent (UA, paper §3.2.3): observation, action masks, decoding, reward, scripted rule.

Observation, 3 + 8 + 4*S_u + 3*J = 29 floats at benchmark capacities (positions relative to the UAV,
in map sides; docs/spaces.md):
  BA command (3):   has a task, task hotspot dx, dy
  own state (8):    x, y, fuel / F_max, water / C_max, status / STATUS_MAX, at a source, at the task
                    hotspot, straight distance home
  per source (4):   dx, dy, quality, is my source (flying to it or at it)   (S_u nearest, by distance)
  per neighbour (3): dx, dy, status / STATUS_MAX                   (J nearest other UAVs)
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

from firefight.levels.slots import hotspot_order
from sim_node import core as C

MACROS = (C.GOTO_WATER, C.SCOOP, C.GOTO_HOTSPOT, C.DROP, C.RETURN)  # head index -> sim command
MACRO_HEAD = np.array([MACROS.index(k) for k in range(5)])          # sim command -> head index
N_MACRO = 5
(H_GOTO_WATER, H_SCOOP, H_GOTO_HOTSPOT, H_DROP, H_RETURN) = range(N_MACRO)  # macro head indices

# observation layout: the BA command, own state, then per source and per neighbour
HAS_TASK, TASK_DX, TASK_DY = range(3)
OWN0 = 3  # own state starts here
OWN = 8
(OWN_X, OWN_Y, OWN_FUEL, OWN_WATER, OWN_STATUS, OWN_AT_SOURCE, OWN_AT_TASK,
 OWN_HOME_DIST) = range(OWN0, OWN0 + OWN)
SRC0 = OWN0 + OWN  # sources start here
SRC_W, NEIGH_W = 4, 3
SRC_DX, SRC_DY, SRC_Q, SRC_TARGET = range(SRC_W)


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
def ua_features(b, i, task, prm, uf, ui, hf, hi, sf, ei, geo, tmp, n_uav, n_src, n_hot, side,
                n_sources_obs, n_neigh, obs, mask, src_slot):
    """UA i's observation of environment b into obs (29), mask into mask (5 + the source head's
    slots), slot -> source id; `task` is the hotspot its BA gave it (-1 none)."""
    obs[:] = 0.0
    mask[:] = False
    x = uf[b, i, C.UX]
    y = uf[b, i, C.UY]
    home_site = ui[b, i, C.HOME]
    sites = geo.sites
    # BA command
    if task >= 0 and hi[b, task, C.PRESENT] != 0:
        obs[HAS_TASK] = 1.0
        obs[TASK_DX] = (hf[b, task, C.HX] - x) / side
        obs[TASK_DY] = (hf[b, task, C.HY] - y) / side
    # own state
    obs[OWN_X] = x / side
    obs[OWN_Y] = y / side
    obs[OWN_FUEL] = uf[b, i, C.FUEL] / prm[C.P_FUEL_CAP]
    obs[OWN_WATER] = uf[b, i, C.WATER] / prm[C.P_WATER_CAP]
    obs[OWN_STATUS] = ui[b, i, C.STATUS] / C.STATUS_MAX
    obs[OWN_AT_SOURCE] = 1.0 if ui[b, i, C.AT_SOURCE] >= 0 else 0.0
    obs[OWN_AT_TASK] = 1.0 if (task >= 0 and ui[b, i, C.AT_HOT] == task) else 0.0
    obs[OWN_HOME_DIST] = math.hypot(sites[b, home_site, 0] - x, sites[b, home_site, 1] - y) / side
    # sources, nearest first
    o = SRC0
    _nearest(sf[b, :, 0], sf[b, :, 1], -1, x, y, src_slot)
    # my source: the one I fly to, or the one I am at (at a holding slot, up to a few km off its
    # point, it need not be the nearest)
    flying_to = ui[b, i, C.TARGET] if (ui[b, i, C.TASK] == C.GOTO_WATER and ui[b, i, C.DONE] == 0) else -1
    mine = flying_to if flying_to >= 0 else ui[b, i, C.AT_SOURCE]
    for s in range(n_sources_obs):
        k = src_slot[s]
        if k < 0:
            continue
        obs[o + SRC_W * s + SRC_DX] = (sf[b, k, 0] - x) / side
        obs[o + SRC_W * s + SRC_DY] = (sf[b, k, 1] - y) / side
        obs[o + SRC_W * s + SRC_Q] = sf[b, k, 2]
        obs[o + SRC_W * s + SRC_TARGET] = 1.0 if k == mine else 0.0
    # neighbours, nearest first
    o = SRC0 + SRC_W * n_sources_obs
    near = np.empty(n_neigh, np.int64)
    _nearest(uf[b, :, C.UX], uf[b, :, C.UY], i, x, y, near)
    for s in range(n_neigh):
        j = near[s]
        if j < 0:
            continue
        obs[o + NEIGH_W * s + 0] = (uf[b, j, C.UX] - x) / side
        obs[o + NEIGH_W * s + 1] = (uf[b, j, C.UY] - y) / side
        obs[o + NEIGH_W * s + 2] = ui[b, j, C.STATUS] / C.STATUS_MAX
    # masks: exactly what the simulator would accept now
    if ui[b, i, C.FAILED] == 0 and not C.interruptible(b, i, prm, ui, hf):
        # busy: only continuing the running macro-action is accepted (check_command's own rule)
        running = ui[b, i, C.TASK]
        if running == C.GOTO_WATER:
            for s in range(n_sources_obs):
                if src_slot[s] == ui[b, i, C.TARGET]:
                    mask[N_MACRO + s] = True
                    mask[H_GOTO_WATER] = True
        elif running == C.GOTO_HOTSPOT:
            mask[H_GOTO_HOTSPOT] = task == ui[b, i, C.TARGET]
        else:
            mask[MACRO_HEAD[running]] = True
        return
    for s in range(n_sources_obs):
        k = src_slot[s]
        if k >= 0 and C.check_command(b, i, C.GOTO_WATER, k, prm, uf, ui, hf, hi, sf, ei, geo, tmp,
                                      n_uav, n_src, n_hot)[0] == C.ACCEPTED:
            mask[N_MACRO + s] = True
            mask[H_GOTO_WATER] = True
    mask[H_SCOOP] = C.check_command(b, i, C.SCOOP, 0, prm, uf, ui, hf, hi, sf, ei, geo, tmp, n_uav,
                                    n_src, n_hot)[0] == C.ACCEPTED
    task_refused = C.ACCEPTED
    if task >= 0:
        task_refused = C.check_command(b, i, C.GOTO_HOTSPOT, task, prm, uf, ui, hf, hi, sf, ei, geo, tmp,
                                       n_uav, n_src, n_hot)[0]
        mask[H_GOTO_HOTSPOT] = task_refused == C.ACCEPTED
    mask[H_DROP] = C.check_command(b, i, C.DROP, 0, prm, uf, ui, hf, hi, sf, ei, geo, tmp, n_uav, n_src,
                                   n_hot)[0] == C.ACCEPTED
    mask[H_RETURN] = C.check_command(b, i, C.RETURN, 0, prm, uf, ui, hf, hi, sf, ei, geo, tmp, n_uav,
                                     n_src, n_hot)[0] == C.ACCEPTED
    # The one rule beyond feasibility: at a lake with water aboard and a task out of fuel reach,
    # goto_water is a hold that can last the episode (a deterministic policy stuck in it let the
    # fire grow to the time limit, docs/training.md); home to refuel is the way on, as the
    # scripted rule does. Holding stays open without a task, or while the task's slots are taken.
    if task_refused == C.R_FUEL and uf[b, i, C.WATER] > 0 and ui[b, i, C.AT_SOURCE] >= 0 and mask[H_RETURN]:
        mask[H_GOTO_WATER] = False
        mask[N_MACRO:N_MACRO + n_sources_obs] = False


@njit(cache=True)
def ua_features_rows(envs, uavs, tasks, prm, uf, ui, hf, hi, sf, ei, geo, n_uav, n_src, n_hot, side,
                     n_sources_obs, n_neigh, obs, mask, src_slot):
    """ua_features for many (environment, UAV) rows in one call (the batched path); `tasks` is
    (B, N), the BA task each UAV holds."""
    tmp = np.zeros((geo.gdist.shape[1] + 2, 2))
    for r in range(envs.shape[0]):
        b, i = envs[r], uavs[r]
        ua_features(b, i, tasks[b, i], prm, uf, ui, hf, hi, sf, ei, geo, tmp, n_uav, n_src, n_hot, side,
                    n_sources_obs, n_neigh, obs[r], mask[r], src_slot[r])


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
    has_task, tdx, tdy = o[HAS_TASK] > 0, o[TASK_DX], o[TASK_DY]
    water, status = o[OWN_WATER], round(o[OWN_STATUS] * C.STATUS_MAX)
    at_source, at_task = o[OWN_AT_SOURCE] > 0, o[OWN_AT_TASK] > 0
    src = o[SRC0:SRC0 + SRC_W * n_src].reshape(n_src, SRC_W)
    src_ok = m[N_MACRO:N_MACRO + n_src]
    if not m[:N_MACRO].any():
        return -1, 0
    if status == C.ST_WAITING_TAKEOFF:  # a flight accepted, waiting to take off: only continuing is open
        macro = int(np.flatnonzero(m[:N_MACRO])[0])
        return macro, (int(np.flatnonzero(src_ok)[0]) if macro == H_GOTO_WATER else 0)
    if status in (C.ST_TO_WATER, C.ST_SCOOPING, C.ST_RETURNING, C.ST_TO_HOTSPOT):  # keep at it
        if status == C.ST_TO_WATER:
            cur = np.flatnonzero(src[:, SRC_TARGET] > 0)
            if cur.size and src_ok[cur[0]]:
                return H_GOTO_WATER, int(cur[0])
        for macro, st in ((H_SCOOP, C.ST_SCOOPING), (H_RETURN, C.ST_RETURNING), (H_GOTO_HOTSPOT, C.ST_TO_HOTSPOT)):
            if status == st and m[macro]:
                return macro, 0
    if at_task and m[H_DROP]:
        return H_DROP, 0
    if water > 0 and m[H_GOTO_HOTSPOT]:
        return H_GOTO_HOTSPOT, 0
    if at_source and m[H_SCOOP]:
        return H_SCOOP, 0  # top up while at the lake, task or not: the next task needs water
    if water <= 0 and m[H_GOTO_WATER]:
        # to the lake that makes the shortest way on to the task (or just the nearest one)
        cost = np.hypot(src[:, SRC_DX], src[:, SRC_DY])
        if has_task:
            cost = cost + np.hypot(tdx - src[:, SRC_DX], tdy - src[:, SRC_DY])
        cost[~src_ok] = np.inf
        return H_GOTO_WATER, int(np.argmin(cost))
    if has_task and water > 0 and not m[H_GOTO_HOTSPOT] and m[H_RETURN]:
        return H_RETURN, 0  # loaded but the task is out of reach (fuel): refuel at home, then go
    if at_source and water > 0 and m[H_GOTO_WATER]:
        near = np.flatnonzero((src[:, SRC_TARGET] > 0) & src_ok)
        if near.size:
            return H_GOTO_WATER, int(near[0])  # loaded and waiting for a (free) task: hold at the lake
    return H_RETURN, 0  # nothing useful to do: go home (standby at base)


def reward_weights(cfg) -> np.ndarray:
    """levels.yaml rewards.ua packed for reward_of."""
    return np.array([cfg.drop, cfg.scoop, cfg.fuel_per_kg, cfg.time_per_s, cfg.low_fuel, cfg.nofly,
                     cfg.progress_per_km, cfg.scale])


@njit(cache=True)
def reward_of(w, drop_on_task, scooped, fuel_kg, airborne, dt_s, low_fuel, nofly_entries, progress_km):
    """Paper §3.5 UA reward for one step, times `scale`; w from reward_weights."""
    r = 0.0
    if drop_on_task:
        r += w[0]
    if scooped:
        r += w[1]
    if airborne:
        r -= w[2] * fuel_kg + w[3] * dt_s
    if nofly_entries > 0:
        r += w[5]  # the larger penalty only
    elif low_fuel:
        r += w[4]
    r += w[6] * progress_km
    return r * w[7]


def reward(cfg, drop_on_task: bool, scooped: bool, fuel_kg: float, airborne: bool, dt_s: float,
           low_fuel: bool, nofly_entries: int, progress_km: float) -> float:
    return reward_of(reward_weights(cfg), drop_on_task, scooped, fuel_kg, airborne, dt_s, low_fuel,
                     nofly_entries, progress_km)


@njit(cache=True)
def flat_features(b, i, prm, uf, ui, hf, hi, sf, ei, geo, tmp, n_uav, n_src, n_hot, side, i_norm,
                  n_sources_obs, n_neigh, source_head, n_flat_hot, n_flat_src, hot_head, obs, mask,
                  src_slot, hot_slot, glob_src_slot):
    """Flat MAPPO UAV i (paper §5.3): the UA's 29 (its 'task' is its current hotspot target) +
    `n_flat_hot` hotspot slots x 4 + `n_flat_src` source slots x 3. Mask: macro (5), then the
    second head read as a source slot (`source_head`), then as a hotspot slot (`hot_head`)."""
    task = ui[b, i, C.TARGET] if ui[b, i, C.TASK] == C.GOTO_HOTSPOT else -1
    d_ua = SRC0 + SRC_W * n_sources_obs + NEIGH_W * n_neigh
    ua_mask = np.zeros(N_MACRO + source_head, np.bool_)
    ua_features(b, i, task, prm, uf, ui, hf, hi, sf, ei, geo, tmp, n_uav, n_src, n_hot, side,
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
            mask[H_GOTO_WATER] = True
    mask[H_SCOOP] = ua_mask[H_SCOOP]
    for s in range(min(n, hot_head)):
        if C.check_command(b, i, C.GOTO_HOTSPOT, hot_slot[s], prm, uf, ui, hf, hi, sf, ei, geo, tmp,
                           n_uav, n_src, n_hot)[0] == C.ACCEPTED:
            mask[N_MACRO + source_head + s] = True
            mask[H_GOTO_HOTSPOT] = True
    mask[H_DROP] = ua_mask[H_DROP]
    mask[H_RETURN] = ua_mask[H_RETURN]

