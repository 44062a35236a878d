"""What only the centralised trainer sees (CTDE, paper §4.3): each level's reward and the critic
input. Both read the true simulator and the agents' records; no agent ever calls them. The
in-process bus (firefight/runtime/env.py) and the batched path (firefight/runtime/vec_env.py) share these, so the
two cannot drift apart.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from base_node import ba as BA
from command_center_node import cca as CCA
from sim_node import core as C
from uav_node import ua as UA


class RewardModel:
    """Each level's reward per step (paper §3.5; docs/spaces.md), for one scenario and levels.yaml:

        start = model.start(sim, b, tasks)                       # before the step
        r_cca, r_ba, r_ua = model.step(sim, b, start, assigned, tasks)   # after it

    `tasks` are each UAV's task (hotspot, -1 none), `assigned` the CCA's assignment in force."""

    def __init__(self, levels, scenario):
        r = levels.rewards
        self.w_cca, self.w_ba, self.w_ua = CCA.reward_weights(r.cca), BA.reward_weights(r.ba), UA.reward_weights(r.ua)
        self.i_norm = levels.normalisation.intensity
        self.speed = scenario.uav.cruise_speed_kmh

    def start(self, sim: C.FireFightSim, b: int, tasks: np.ndarray) -> tuple:
        intensity = np.zeros(sim.n_hotspots)
        distance = np.zeros(sim.n_uav)
        _intensity_and_distance(b, sim.hf, sim.hi, sim.uf, tasks, intensity, distance)
        return intensity, distance, tasks.copy()

    def step(self, sim: C.FireFightSim, b: int, start: tuple, assigned: np.ndarray, tasks: np.ndarray):
        r_ba = np.zeros(sim.n_bases)
        r_ua = np.zeros(sim.n_uav)
        r_cca = _step_rewards(b, sim.params, sim.uf, sim.ui, sim.hf, sim.hi, sim.ef, sim.so, sim.sof,
                              sim.site_dist, sim.n_bases, sim.n_sources, start[0], start[1], start[2], assigned,
                              tasks, self.w_cca, self.w_ba, self.w_ua, self.speed, self.i_norm, r_ba, r_ua)
        return r_cca, r_ba, r_ua


@njit(cache=True)
def _intensity_and_distance(b, hf, hi, uf, tasks, intensity, distance):
    """Each hotspot's intensity (0 where not present) and each UAV's straight distance to its task
    hotspot (nan without one: the progress potential)."""
    for k in range(intensity.shape[0]):
        intensity[k] = hf[b, k, C.INTENSITY] if hi[b, k, C.PRESENT] != 0 else 0.0
    for i in range(distance.shape[0]):
        k = tasks[i]
        distance[i] = math.hypot(hf[b, k, C.HX] - uf[b, i, C.UX], hf[b, k, C.HY] - uf[b, i, C.UY]) if k >= 0 else np.nan


@njit(cache=True)
def _step_rewards(b, prm, uf, ui, hf, hi, ef, so, sof, site_dist, n_bases, n_src, before, dist_before,
                  tasks_before, assigned, tasks, w_cca, w_ba, w_ua, speed, i_norm, r_ba, r_ua):
    n_hot = before.shape[0]
    n_uav = tasks.shape[0]
    after = np.zeros(n_hot)
    dist_after = np.zeros(n_uav)
    _intensity_and_distance(b, hf, hi, uf, tasks, after, dist_after)
    i_safe = prm[C.P_I_SAFE]
    dt = prm[C.P_DT]
    imb = CCA.imbalance_of(b, assigned, hf, hi, site_dist, n_bases, n_bases + n_src, speed, i_safe, i_norm)
    r_cca = CCA.reward_of(w_cca, after.sum(), ef[b, C.INIT_I], dt, imb)
    # drop in intensity on each base's hotspots (spread counts against it); arrivals excluded
    for j in range(n_bases):
        drop = 0.0
        burning = False
        for k in range(n_hot):
            if assigned[k] == j:
                burning = burning or after[k] > i_safe
                if before[k] > 0:
                    drop += before[k] - after[k]
        # idle: its UAVs without a task and ready for one (on standby at base, or holding at a lake
        # with water: Greedy's reading, docs/assumptions.md) while one of its hotspots burns
        idle = 0
        if burning:
            for i in range(n_uav):
                if ui[b, i, C.HOME] == j and tasks[i] < 0 and (
                        ui[b, i, C.STATUS] == C.ST_STANDBY
                        or (ui[b, i, C.STATUS] == C.ST_HOLDING and uf[b, i, C.WATER] > 0)):
                    idle += 1
        r_ba[j] = BA.reward_of(w_ba, r_cca, drop, idle)
    for i in range(n_uav):
        k = tasks[i]
        # potential-based: only the distance closed on an unchanged task (a new task, none, or a
        # switch earns nothing, so flying away and back nets zero)
        progress = dist_before[i] - dist_after[i] if tasks_before[i] == k else np.nan
        if not math.isfinite(progress):
            progress = 0.0
        dropped = so[b, i, C.SO_DROP_HOT]
        on_task = dropped >= 0 and dropped == k and before[k] > i_safe
        airborne = ui[b, i, C.AT_BASE] == 0 or sof[b, i, C.SOF_DIST] > 0
        r_ua[i] = UA.reward_of(w_ua, on_task, so[b, i, C.SO_SCOOPED] != 0, sof[b, i, C.SOF_FUEL], airborne, dt,
                               so[b, i, C.SO_LOW_FUEL] != 0, so[b, i, C.SO_NOFLY], progress)
    return r_cca


def critic_input(levels, caps, sim: C.FireFightSim, b: int, seed: int, tasks: np.ndarray,
                 cca_action: np.ndarray, ba_actions: list, ua_actions: list) -> np.ndarray:
    """Global state (the CCA observation of the true world, with each base's true available share)
    + the commands in force: per hotspot slot a base one-hot, per BA its last (UAV, hotspot)
    one-hots, per UA its last (macro, source) one-hots (the previous decisions, not the action
    being valued; docs/spaces.md). `tasks` are the UAVs' tasks as their bases hold them."""
    avail = np.array([((sim.ui[b, m, C.FAILED] == 0) & (tasks[m] < 0)).mean()
                      for m in (np.flatnonzero(sim.home == j) for j in range(sim.n_bases))])
    t = int(sim.ei[b, C.T])
    truth = CCA.observe(sim, caps, levels.normalisation.intensity, avail, t / sim.scenario.step_limit,
                        cluster_seed=(seed, t), b=b)
    return np.concatenate([truth.obs, command_one_hots(caps, cca_action, ba_actions, ua_actions)])


def command_one_hots(caps, cca_action, ba_actions, ua_actions) -> np.ndarray:
    """The commands-in-force part of the critic input: K x M base one-hots, then per BA its UAV
    and hotspot one-hots, then per UA its macro and (with goto_water) source one-hots; zeros where
    an agent has no command (None)."""
    cca = np.zeros((caps.hotspots, caps.bases), np.float32)
    for s, m in enumerate(cca_action):
        if m >= 0:
            cca[s, m] = 1.0
    ba = np.zeros((caps.bases, caps.ba_heads), np.float32)
    for j, a in enumerate(ba_actions):
        if a is not None:
            ba[j, a[0]] = 1.0
            ba[j, caps.ba_uavs + a[1]] = 1.0
    ua = np.zeros((caps.uavs, caps.ua_heads), np.float32)
    for i, a in enumerate(ua_actions):
        if a is not None:
            ua[i, a[0]] = 1.0
            if a[0] == UA.H_GOTO_WATER:
                ua[i, UA.N_MACRO + a[1]] = 1.0
    return np.concatenate([cca.reshape(-1), ba.reshape(-1), ua.reshape(-1)])
