"""The Command-Centre Agent (CCA, paper §3.2.1): observation, K heads over M bases, decoding,
reward and the scripted rule.

Observation, 4K + 3M + N(M+3) + 3S + 1 = 165 floats at benchmark capacities (positions in map
sides; docs/spaces.md):
  per hotspot slot (4): x, y, intensity / I_norm, priority / 10
        (active hotspots; descending priority and intensity, then distance to the nearest base)
  per base (3):         x, y, available UAV share (from the BA summaries)
  per UAV (M+3):        home-base one-hot, x, y, status / STATUS_MAX
  per source (3):       x, y, quality
  mission time (1):     step / step limit
Heads: one categorical over the M bases per hotspot slot; the joint log-probability sums the valid
heads (paper §4.1). With more active hotspots than K, they are clustered into K groups by k-means
(scipy, seeded by episode and step) and each group is a slot: its centroid, summed intensity and
highest priority; the group's base takes all its hotspots (paper §3.2.1).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.cluster.vq import kmeans2

from firefight.levels.slots import hotspot_order
from sim_node import core as C

HOT_W, BASE_W, SRC_W = 4, 3, 3  # per hotspot slot, per base, per source; a UAV takes M + 3
BASE_AVAIL = 2                  # a base's available-UAV share, after its x, y


def offsets(K: int, M: int, N: int) -> tuple[int, int, int]:
    """Where the base, UAV and source groups start in the observation (hotspots start at 0; the
    mission time follows the sources)."""
    base = HOT_W * K
    uav = base + BASE_W * M
    return base, uav, uav + N * (M + 3)


@njit(cache=True)
def cca_features(b, ent_x, ent_y, ent_i, ent_p, sites, n_bases, base_avail, uf, ui, sf, n_uav, n_src,
                 side, i_norm, t_frac, K, M, N, S, obs, slot_ent):
    """Environment b's observation into obs (165) and slot_ent (K: entity index per slot, -1 empty)."""
    obs[:] = 0.0
    slot_ent[:] = -1
    n = ent_x.shape[0]
    dist = np.empty(n)
    for e in range(n):
        best = np.inf
        for m in range(n_bases):
            best = min(best, np.hypot(ent_x[e] - sites[b, m, 0], ent_y[e] - sites[b, m, 1]))
        dist[e] = best
    ids = np.arange(n)
    hotspot_order(ids, ent_p, ent_i, dist)
    for s in range(min(n, K)):
        e = ids[s]
        slot_ent[s] = e
        obs[HOT_W * s + 0] = ent_x[e] / side
        obs[HOT_W * s + 1] = ent_y[e] / side
        obs[HOT_W * s + 2] = ent_i[e] / i_norm
        obs[HOT_W * s + 3] = ent_p[e] / 10.0
    o = HOT_W * K
    for m in range(n_bases):
        obs[o + BASE_W * m + 0] = sites[b, m, 0] / side
        obs[o + BASE_W * m + 1] = sites[b, m, 1] / side
        obs[o + BASE_W * m + BASE_AVAIL] = base_avail[m]
    o = HOT_W * K + BASE_W * M
    w = M + 3
    for i in range(n_uav):
        obs[o + w * i + ui[b, i, C.HOME]] = 1.0
        obs[o + w * i + M + 0] = uf[b, i, C.UX] / side
        obs[o + w * i + M + 1] = uf[b, i, C.UY] / side
        obs[o + w * i + M + 2] = ui[b, i, C.STATUS] / C.STATUS_MAX
    o = HOT_W * K + BASE_W * M + N * w
    for s in range(n_src):
        obs[o + SRC_W * s + 0] = sf[b, s, 0] / side
        obs[o + SRC_W * s + 1] = sf[b, s, 1] / side
        obs[o + SRC_W * s + 2] = sf[b, s, 2]
    obs[o + SRC_W * S] = t_frac


@njit(cache=True)
def cca_features_hotspots(b, hf, hi, i_safe, sites, n_bases, base_avail, uf, ui, sf, n_uav, n_src, side,
                          i_norm, t_frac, K, M, N, S, obs, slot_ent):
    """cca_features with every active hotspot its own entity (no clustering); slot_ent holds
    hotspot ids. Returns the number of active hotspots."""
    n_hot = hf.shape[1]
    ids = np.empty(n_hot, np.int64)
    n = 0
    for k in range(n_hot):
        if hi[b, k, C.PRESENT] != 0 and hf[b, k, C.INTENSITY] > i_safe:
            ids[n] = k
            n += 1
    ids = ids[:n]
    cca_features(b, hf[b, ids, C.HX], hf[b, ids, C.HY], hf[b, ids, C.INTENSITY],
                 hi[b, ids, C.PRIORITY].astype(np.float64), sites, n_bases, base_avail, uf, ui, sf,
                 n_uav, n_src, side, i_norm, t_frac, K, M, N, S, obs, slot_ent)
    for s in range(K):
        if slot_ent[s] >= 0:
            slot_ent[s] = ids[slot_ent[s]]
    return n


@dataclass
class CcaObservation:
    obs: np.ndarray          # (D,)
    mask: np.ndarray         # (K*M,) head k's base m valid
    slot_members: list       # per slot: the hotspot ids it stands for


def observe(view: C.FireFightSim, caps, i_norm: float, base_avail: np.ndarray, t_frac: float,
            cluster_seed: tuple[int, ...], b: int = 0) -> CcaObservation:
    """The CCA's observation of environment b of a world (the agent's WorldView, or the simulator
    itself for the critic and the batched path)."""
    sc = view.scenario
    K, M, N, S = caps.hotspots, caps.bases, caps.uavs, caps.sources
    safe, side = sc.hotspots.safe_intensity, sc.map.side_km
    obs = np.zeros(caps.cca_obs)
    slot_ent = np.zeros(K, np.int64)
    n_active = cca_features_hotspots(b, view.hf, view.hi, safe, view.sites, view.n_bases, base_avail,
                                     view.uf, view.ui, view.sf, view.n_uav, view.n_sources, side,
                                     i_norm, t_frac, K, M, N, S, obs, slot_ent)
    if n_active <= K:
        slots = [[int(k)] if k >= 0 else [] for k in slot_ent]
    else:  # more active hotspots than slots: K-means into K groups, one slot each
        hf, hi = view.hf[b], view.hi[b]
        active = np.flatnonzero((hi[:, C.PRESENT] != 0) & (hf[:, C.INTENSITY] > safe))
        pts = hf[active][:, [C.HX, C.HY]]
        with warnings.catch_warnings():  # an empty cluster is expected (co-located hotspots) and dropped below
            warnings.filterwarnings("ignore", "One of the clusters is empty", UserWarning)
            _, label = kmeans2(pts, K, seed=np.random.default_rng(list(cluster_seed)), minit="++")
        groups = [g for g in (np.flatnonzero(label == c) for c in range(K)) if g.size]
        members = [active[g].tolist() for g in groups]
        ex = np.array([pts[g, 0].mean() for g in groups])
        ey = np.array([pts[g, 1].mean() for g in groups])
        ei_ = np.array([hf[active[g], C.INTENSITY].sum() for g in groups])
        ep = np.array([hi[active[g], C.PRIORITY].max() for g in groups], np.float64)
        cca_features(b, ex, ey, ei_, ep, view.sites, view.n_bases, base_avail, view.uf, view.ui, view.sf,
                     view.n_uav, view.n_sources, side, i_norm, t_frac, K, M, N, S, obs, slot_ent)
        slots = [members[e] if e >= 0 else [] for e in slot_ent]
    mask = np.zeros((K, M), bool)
    mask[slot_ent >= 0, : view.n_bases] = True
    return CcaObservation(obs.astype(np.float32), mask.reshape(-1), slots)


def decode(actions: np.ndarray, observation: CcaObservation, n_hotspots: int) -> np.ndarray:
    """Per-slot base choices -> the base in charge of every hotspot (-1: none)."""
    assigned = np.full(n_hotspots, -1, np.int64)
    for slot, base in enumerate(actions):
        if base >= 0:
            assigned[observation.slot_members[slot]] = base
    return assigned


def scripted_logits(obs: np.ndarray, mask: np.ndarray, caps, cycle: float = 1.0) -> np.ndarray:
    """Nearest base by flight time, with load balance: slot by slot (most urgent first), the base
    minimising distance + cycle * (hotspots it already got + 1) / its working UAVs, all in map
    sides (a water-fire-water cycle is about one map side of flying); UAVs are counted off the
    one-hots and status codes, so a base whose UAVs have all failed gets nothing."""
    K, M, N = caps.hotspots, caps.bases, caps.uavs
    logits = np.full(mask.shape, -1e9, np.float32)
    for r in range(obs.shape[0]):
        m = mask[r].reshape(K, M)
        o_base, o_uav, o_src = offsets(K, M, N)
        base = obs[r, o_base:o_uav].reshape(M, BASE_W)
        per_uav = obs[r, o_uav:o_src].reshape(N, M + 3)
        working = per_uav[:, M + 2] * C.STATUS_MAX < C.ST_FAILED - 0.5  # failed or in repair: not counted
        uavs = (per_uav[:, :M] * working[:, None]).sum(axis=0)
        load = np.zeros(M)
        for s in range(K):
            if not m[s].any():
                continue
            hx, hy = obs[r, HOT_W * s], obs[r, HOT_W * s + 1]
            cost = np.hypot(base[:, 0] - hx, base[:, 1] - hy) + cycle * (load + 1) / np.maximum(uavs, 1e-9)
            cost[~m[s]] = np.inf
            j = int(np.argmin(cost))
            load[j] += 1
            logits[r, s * M + j] = 0.0
    return logits


def imbalance(view: C.FireFightSim, assigned: np.ndarray, i_norm: float, b: int = 0) -> float:
    """Variance over bases of their workload: the estimated round-trip flight time (h) to their
    hotspots plus the priority-weighted intensity of those hotspots (paper §3.5)."""
    sc = view.scenario
    return imbalance_of(b, assigned, view.hf, view.hi, view.site_dist, view.n_bases, view.n_bases + view.n_sources,
                        sc.uav.cruise_speed_kmh, sc.hotspots.safe_intensity, i_norm)


@njit(cache=True)
def imbalance_of(b, assigned, hf, hi, site_dist, n_bases, hot0, speed, i_safe, i_norm):
    work = np.zeros(n_bases)
    for k in range(assigned.shape[0]):
        j = assigned[k]
        if j >= 0 and hi[b, k, C.PRESENT] != 0 and hf[b, k, C.INTENSITY] > i_safe:
            trip = 2.0 * site_dist[b, hot0 + k, j] / speed
            work[j] += trip + hi[b, k, C.PRIORITY] / 10.0 * hf[b, k, C.INTENSITY] / i_norm
    return work.var()


def reward_weights(cfg) -> np.ndarray:
    """levels.yaml rewards.cca packed for reward_of."""
    return np.array([cfg.w_fire, cfg.w_time, cfg.w_balance, cfg.fire_scale, cfg.time_unit_s])


@njit(cache=True)
def reward_of(w, total_intensity, initial_intensity, dt_s, imbalance_value):
    """Paper §3.5: -w_f * sum I - w_t * dt - w_b * Imbalance, with sum I in units of the initial
    aggregate intensity and dt in minutes (levels.yaml); w from reward_weights."""
    fire = total_intensity / max(1.0, initial_intensity) / w[3]
    return -(w[0] * fire + w[1] * dt_s / w[4] + w[2] * imbalance_value)


def reward(cfg, total_intensity: float, initial_intensity: float, dt_s: float, imbalance_value: float) -> float:
    return reward_of(reward_weights(cfg), total_intensity, initial_intensity, dt_s, imbalance_value)
