"""The GA's plan-cost model: the J of a task plan, for a whole population in one compiled call.

A plan gives each UAV an ordered list of hotspots (the GA's chromosome row, paper §5.3: a gene is
a hotspot index, 0 = none). Each task is one sortie, played out exactly as `PlanExecutor` flies it
in the simulator:

  - a UAV with water flies to the hotspot and drops; one without water first flies to the usable
    source that makes position -> source -> hotspot shortest, and scoops to full;
  - a leg is flown only if the sortie's remaining legs and the way home fit the fuel above the
    reserve (the simulator's sortie rule, checked ahead); else the UAV returns to base to refuel;
    a task no sortie from base can afford is dropped;
  - at most `max_uavs_per_hotspot` UAVs hold a hotspot (from take-off to the drop); a UAV whose
    next hotspot is held waits where it is;
  - a task whose hotspot is already out is skipped; a UAV with no task left holds where it is;
  - the separation rules (docs/simulator.md, 'Separation'): a flight from a base takes off in the
    base's next free take-off slot (`takeoffs_per_base_per_step`, first come first served, as the
    simulator queues them); a flight to a source goes to the free holding slot on its ring nearest
    to the UAV (the simulator's choice), held until the UAV's next flight; the fuel checks add the
    ring's diameter (2 R) as the simulator's sortie rule does. Ring slots over a hotspot (more than
    one UAV per hotspot) are not modelled: the model flies to the hotspot point, so it is exact
    only with one holding slot per hotspot (the default `max_uavs_per_hotspot: 1`).

Distances follow the environment's flight mode: straight lines for direct flight (the GA), the
simulator's shortest paths around the no-fly zones for planned flight (the optimiser's executor).

Everything runs on the simulator's step clock (dt = 10 s): a flight of d km takes
ceil(d / step_km) steps, a scoop ceil(deficit / (rate dt)) steps, a drop one step, and a UAV's
next command comes the step after its macro-action ends. Decisions at one step see the state at
the start of that step and are taken in UAV index order, as the simulator processes commands.

Intensity between drops grows by its expectation per step, `1 + (growth - 1) p`, with p the spread
probability at the suite's mean wind (the fluctuation is zero-mean and p is linear in the wind); a
drop takes `eta * water` off. With spread off the model is exact (tested against the simulator,
with the separation rules on and off).

Over the plan horizon (`plan_horizon_min`, or until every hotspot is out) the model returns the
three J components of paper §2.3 as the episode would accrue them from now: time (min), fire
(sum of intensity x dt / 60 over the episode's initial aggregate intensity) and fuel (t).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from firefight.baselines.greedy import timed_decision
from sim_node import core as C
from sim_node import geometry

ARRIVE_TOL_KM = C.ARRIVE_TOL_KM
FUEL_TOL = C.FUEL_TOL
NEVER = 1 << 40  # a step that never comes

# model parameters packed into one float array (M_*)
(M_STEP_KM, M_FUEL_PER_KM, M_RESERVE, M_FUEL_CAP, M_WATER_CAP, M_SCOOP_PER_STEP, M_ETA, M_I_SAFE,
 M_GROWTH, M_HORIZON, M_MAX_PER_HOT, M_RESIDUAL, M_NORM, M_DT_MIN, M_W_TIME, M_W_FIRE,
 M_W_COST, M_GROWTH2, M_TAKEOFFS, M_SRC_RING2, M_HOT_RING2) = range(21)
N_MODEL_PARAMS = 21

# columns of a plan's result
R_TIME_MIN, R_FIRE, R_FUEL_T, R_J = range(4)

# event log (plan_schedule): one row per macro-action the model plays out
LOG_STEP, LOG_UAV, LOG_KIND, LOG_TARGET, LOG_END, LOG_FUEL_AFTER, LOG_WATER_AFTER = range(7)


class PlanInstance(NamedTuple):
    """Everything the model needs about one environment at one decision, as arrays.

    Points are the places a UAV can be when it decides: each UAV's start point (where it will be
    when its running macro-action ends), the hotspots, the bases, the sources, then the sources'
    usable holding slots, in that order."""
    prm: np.ndarray         # (N_MODEL_PARAMS,)
    dist: np.ndarray        # (P, P) km between points
    steps: np.ndarray       # (P, P) steps a flight between them takes
    via: np.ndarray         # (P, K) best usable source (point index) on the way from a point to hotspot k; -1 none
    hot_point: np.ndarray   # (K,) point index of each hotspot
    hot_i: np.ndarray       # (K,) intensity now
    hot_ids: np.ndarray     # (K,) the simulator's hotspot index
    hot_priority: np.ndarray  # (K,) priority 1..10 (the optimiser's skip penalty)
    is_source: np.ndarray   # (P,) bool: a usable source or one of its holding slots (a UAV there scoops)
    uav_ready: np.ndarray   # (N,) step (from now) of the UAV's next decision
    uav_point: np.ndarray   # (N,) point where it decides next
    uav_fuel: np.ndarray    # (N,) fuel then
    uav_water: np.ndarray   # (N,) water then
    uav_home: np.ndarray    # (N,) point index of its base
    uav_commit: np.ndarray  # (N,) hotspot (model index) it is committed to drop on at uav_ready, -1 none
    uav_ok: np.ndarray      # (N,) bool: operational (a failed UAV takes no task)
    uav_flying: np.ndarray  # (N,) km left of the flight under way now (its fuel is burnt in the window)
    xy: np.ndarray          # (P, 2) where each point is (the nearest free slot is chosen by straight km)
    slot_point: np.ndarray  # (P, Q) a source point's usable holding slots (point indices), -1 elsewhere
    uav_slot: np.ndarray    # (N,) the slot point a UAV holds now, -1 none
    uav_takeoff: np.ndarray  # (N,) step (from now) its flight under way leaves the ground (0: airborne)
    base_last: np.ndarray   # (P,) a base point's last take-off step already queued (-1 none)
    base_count: np.ndarray  # (P,) take-offs queued at that step
    start_t: int            # the simulator step of the decision


@njit(cache=True)
def flight_steps(d, step_km):
    """Steps the simulator takes to fly d km: it arrives in the step where d - flown <= step_km."""
    return max(1, int(math.ceil((d - ARRIVE_TOL_KM) / step_km)))


@njit(cache=True)
def point_distances(xy, step_km):
    n = xy.shape[0]
    dist = np.zeros((n, n))
    steps = np.zeros((n, n), np.int64)
    for a in range(n):
        for b in range(n):
            d = math.hypot(xy[b, 0] - xy[a, 0], xy[b, 1] - xy[a, 1])
            dist[a, b] = d
            steps[a, b] = flight_steps(d, step_km)
    return dist, steps


@njit(cache=True)
def best_sources(dist, hot_point, src_points):
    """For every point and hotspot, the source that makes point -> source -> hotspot shortest
    (lowest index on a tie, as the executor chooses)."""
    n, k_n = dist.shape[0], hot_point.shape[0]
    via = np.full((n, k_n), -1, np.int64)
    for a in range(n):
        for k in range(k_n):
            best = np.inf
            for s in src_points:
                d = dist[a, s] + dist[s, hot_point[k]]
                if d < best:
                    best = d
                    via[a, k] = s
    return via


def expected_growth(sc) -> tuple[float, float]:
    """Per step of an active hotspot, the factors of E[I] and of E[I^2]: 1 + (growth - 1) p and
    1 + (growth^2 - 1) p, with p the spread probability at the suite's mean wind."""
    f = sc.fire
    if not f.spread:
        return 1.0, 1.0
    p = C.spread_probability(sc.wind.mean_mps, f.slope_deg, f.p_base, f.p_wind_per_mps, f.p_slope, f.p_max)
    return 1.0 + (f.growth - 1.0) * p, 1.0 + (f.growth ** 2 - 1.0) * p


def plan_instance(sim: C.FireFightSim, b: int, horizon_min: float) -> PlanInstance:
    """The model's view of environment b now: hotspots active now, every UAV's next decision."""
    sc, prm = sim.scenario, sim.params
    uf, ui, hf, hi = sim.uf[b], sim.ui[b], sim.hf[b], sim.hi[b]
    step_km = prm[C.P_STEP_KM]
    present = hi[:, C.PRESENT] != 0
    active = present & (hf[:, C.INTENSITY] > prm[C.P_I_SAFE])
    hot_ids = np.flatnonzero(active)
    n, k_n = sim.n_uav, hot_ids.size
    model_of = np.full(sim.n_hotspots, -1, np.int64)
    model_of[hot_ids] = np.arange(k_n)
    usable = np.flatnonzero(sim.sf[b, :, 2] >= prm[C.P_Q_THRESH])

    ready = np.zeros(n, np.int64)
    takeoff = np.zeros(n, np.int64)
    flying = np.zeros(n)
    start = uf[:, [C.UX, C.UY]].copy()
    fuel = uf[:, C.FUEL].copy()
    water = uf[:, C.WATER].copy()
    commit = np.full(n, -1, np.int64)
    ok = ui[:, C.FAILED] == 0
    for i in range(n):
        task, running = ui[i, C.TASK], ui[i, C.TASK] >= 0 and ui[i, C.DONE] == 0
        if running and not C.interruptible(b, i, prm, sim.ui, sim.hf):
            if task in (C.GOTO_WATER, C.GOTO_HOTSPOT, C.RETURN):
                wps = sim.wp[b, i, ui[i, C.WP_I]:ui[i, C.WP_N]]
                legs = np.diff(np.vstack([uf[i, [C.UX, C.UY]], wps]), axis=0)
                left = float(np.hypot(legs[:, 0], legs[:, 1]).sum())
                ready[i] = flight_steps(left, step_km)  # plus its wait for take-off, below
                flying[i] = left
                start[i] = wps[-1]
                fuel[i] -= prm[C.P_FUEL_PER_KM] * left
                if task == C.RETURN:
                    fuel[i] = prm[C.P_FUEL_CAP]
                elif task == C.GOTO_HOTSPOT:
                    commit[i] = model_of[ui[i, C.TARGET]]
            elif task == C.SCOOP:
                ready[i] = int(math.ceil((prm[C.P_WATER_CAP] - water[i]) / (prm[C.P_SCOOP] * prm[C.P_DT])))
                water[i] = prm[C.P_WATER_CAP]
        elif (task == C.GOTO_HOTSPOT and ui[i, C.AT_HOT] == ui[i, C.TARGET] and water[i] > 0
              and model_of[ui[i, C.TARGET]] >= 0):
            commit[i] = model_of[ui[i, C.TARGET]]  # arrived loaded: it drops now
    # UAVs waiting at their base for a take-off slot leave in the simulator's order: by the step
    # their flight was accepted, then index, `takeoffs_per_base_per_step` per step
    limit = int(prm[C.P_TAKEOFFS])
    base_last = np.full(sim.n_bases, -1, np.int64)
    base_count = np.zeros(sim.n_bases, np.int64)
    # (one whose hotspot went out while it waited is re-decided now; the simulator would keep its
    # place in the queue, the model queues it anew: the one case the model does not follow)
    waiting = [i for i in range(n) if ui[i, C.AT_BASE] != 0 and ui[i, C.DONE] == 0
               and ui[i, C.TASK] in (C.GOTO_WATER, C.GOTO_HOTSPOT) and not C.interruptible(b, i, prm, sim.ui, sim.hf)]
    if limit > 0:
        for i in sorted(waiting, key=lambda i: (ui[i, C.READY_STEP], i)):
            j = ui[i, C.HOME]
            takeoff[i] = base_count[j] // limit
            base_count[j] += 1
        for j in range(sim.n_bases):
            if base_count[j]:
                base_last[j], base_count[j] = (base_count[j] - 1) // limit, (base_count[j] - 1) % limit + 1
    ready += takeoff
    bases = sim.sites[b, :sim.n_bases]
    sources = sim.sf[b, :, :2]
    src_site = sim.n_bases + usable  # the usable sources' site indices, and their usable slots' sites
    slot_sites = [[int(sim.slot_site[b, s, q]) for q in range(sim.slot_site.shape[2])
                   if sim.slot_ok[b, s, q] and sim.slot_site[b, s, q] != s] for s in src_site]
    n_slot = sum(len(r) for r in slot_sites)
    slot_xy = sim.sites[b, [a for r in slot_sites for a in r]].reshape(n_slot, 2)
    xy = np.vstack([start, hf[hot_ids][:, [C.HX, C.HY]], bases, sources, slot_xy])
    dist, steps = point_distances(xy, step_km)
    hot_point = n + np.arange(k_n)
    base0 = n + k_n
    src0 = base0 + sim.n_bases
    slot0 = src0 + sim.n_sources
    point_of_site = {}  # slot site -> its point
    slot_point = np.full((len(xy), max([1] + [len(r) for r in slot_sites])), -1, np.int64)
    c = slot0
    for s, r in zip(usable, slot_sites):
        for q, a in enumerate(r):
            slot_point[src0 + s, q] = c
            point_of_site[a] = c
            c += 1
    held = np.full(n, -1, np.int64)
    for i in range(n):  # the source slots held now (a slot is held from the flight there to the next flight)
        site, q = ui[i, C.SLOT_SITE], ui[i, C.SLOT]
        if q >= 0 and sim.n_bases <= site < sim.n_bases + sim.n_sources:
            held[i] = point_of_site.get(int(sim.slot_site[b, site, q]), -1)
    if sim.ei[b, C.PLANNED]:  # planned flight: shortest paths around the no-fly zones
        dist, steps = _planned_distances(sim, b, xy, hot_ids, n, held, point_of_site)
    src_points = src0 + usable
    is_source = np.zeros(len(xy), bool)
    is_source[src_points] = True
    is_source[slot0:] = True
    # a UAV that will decide at its base or at a source decides at that site's point, so the model
    # knows it is there (to refuel-or-drop a task, to scoop) exactly when the executor does
    point = np.arange(n)
    for i in range(n):
        running = ui[i, C.TASK] >= 0 and ui[i, C.DONE] == 0
        if (ui[i, C.AT_BASE] != 0 and not running) or (running and ui[i, C.TASK] == C.RETURN):
            point[i] = base0 + ui[i, C.HOME]
        elif running and ui[i, C.TASK] == C.GOTO_WATER:
            point[i] = held[i] if held[i] >= 0 else src0 + ui[i, C.TARGET]
        elif ui[i, C.AT_SOURCE] >= 0:
            point[i] = held[i] if held[i] >= 0 else src0 + ui[i, C.AT_SOURCE]
    via = best_sources(dist, hot_point, src_points)
    base_last_p = np.full(len(xy), -1, np.int64)
    base_count_p = np.zeros(len(xy), np.int64)
    base_last_p[base0:src0], base_count_p[base0:src0] = base_last, base_count

    m = np.zeros(N_MODEL_PARAMS)
    m[M_STEP_KM] = step_km
    m[M_FUEL_PER_KM] = prm[C.P_FUEL_PER_KM]
    m[M_RESERVE] = prm[C.P_RESERVE]
    m[M_FUEL_CAP] = prm[C.P_FUEL_CAP]
    m[M_WATER_CAP] = prm[C.P_WATER_CAP]
    m[M_SCOOP_PER_STEP] = prm[C.P_SCOOP] * prm[C.P_DT]
    m[M_ETA] = prm[C.P_ETA]
    m[M_I_SAFE] = prm[C.P_I_SAFE]
    m[M_GROWTH], m[M_GROWTH2] = expected_growth(sc)
    m[M_HORIZON] = round(horizon_min * 60 / prm[C.P_DT])
    m[M_MAX_PER_HOT] = prm[C.P_MAX_PER_HOT]
    m[M_RESIDUAL] = float(hf[present & ~active, C.INTENSITY].sum())  # out hotspots still count in J_fire
    m[M_NORM] = max(1.0, sim.ef[b, C.INIT_I])
    m[M_DT_MIN] = prm[C.P_DT] / 60.0
    m[M_W_TIME], m[M_W_FIRE], m[M_W_COST] = sc.objective.w_time, sc.objective.w_fire, sc.objective.w_cost
    m[M_TAKEOFFS] = limit
    m[M_SRC_RING2] = 2.0 * prm[C.P_SRC_RING_KM]
    m[M_HOT_RING2] = 2.0 * prm[C.P_HOT_RING_KM]
    return PlanInstance(m, dist, steps, via, hot_point, hf[hot_ids, C.INTENSITY].copy(), hot_ids,
                        hi[hot_ids, C.PRIORITY].copy(), is_source,
                        ready, point, fuel, water, base0 + ui[:, C.HOME], commit, ok,
                        flying, xy, slot_point, held, takeoff, base_last_p, base_count_p, int(sim.ei[b, C.T]))


def _planned_distances(sim: C.FireFightSim, b: int, xy: np.ndarray, hot_ids: np.ndarray, n: int,
                       held: np.ndarray, point_of_site: dict):
    """Point-to-point planned km: the simulator's site tables where both ends are sites (holding
    slots are sites of those tables), else a shortest-path query from the point (a UAV that will
    decide in mid-air)."""
    ui = sim.ui[b]
    n_b, n_s = sim.n_bases, sim.n_sources
    hot0 = n_b + n_s
    slot_of_point = {c: a for a, c in point_of_site.items()}
    site = np.concatenate([np.full(n, -1), hot0 + hot_ids, np.arange(n_b), n_b + np.arange(n_s),
                           [slot_of_point[c] for c in range(n + len(hot_ids) + n_b + n_s, len(xy))]]).astype(np.int64)
    for i in range(n):  # the site where each UAV decides next, if it is at one
        running = ui[i, C.TASK] >= 0 and ui[i, C.DONE] == 0
        if running and ui[i, C.TASK] == C.RETURN:
            site[i] = ui[i, C.HOME]
        elif running and ui[i, C.TASK] == C.GOTO_WATER:
            site[i] = slot_of_point[held[i]] if held[i] >= 0 else n_b + ui[i, C.TARGET]
        elif running and ui[i, C.TASK] == C.GOTO_HOTSPOT:
            site[i] = hot0 + ui[i, C.TARGET]
        else:
            site[i] = C.site_of(b, i, sim.ui, sim.geo, n_b, n_s)
    known = site >= 0
    dist = np.zeros((len(xy), len(xy)))
    dist[np.ix_(known, known)] = sim.site_dist[b][np.ix_(site[known], site[known])]
    tmp = np.zeros((sim.wp.shape[2], 2))
    g = sim.geo
    for a in np.flatnonzero(~known):
        for c in range(n, len(xy)):
            dist[a, c] = geometry.shortest_path(xy[a, 0], xy[a, 1], xy[c, 0], xy[c, 1], g.infl[b], g.poly_n[b],
                                                sim.ei[b, C.N_POLY], g.nodes[b], g.node_ok[b], sim.ei[b, C.N_NODES],
                                                g.gdist[b], g.gnxt[b], tmp)[0]
    steps = np.vectorize(lambda d: flight_steps(d, sim.params[C.P_STEP_KM]))(dist).astype(np.int64)
    return dist, steps


@njit(cache=True)
def _advance(k, t, hot_i, hot_v, hot_t, out_time, fire, g, g2, burning):
    """Carry hotspot k's intensity (mean and variance, given it still burns) from its last update
    to step t, summing its expectation (times P(burning)) into J_fire's sum."""
    n = t - hot_t[k]
    if n <= 0:
        return
    if out_time[k] <= hot_t[k]:  # out: its residual intensity stays
        fire[0] += hot_i[k] * n
    elif g == 1.0:
        fire[0] += burning[k] * hot_i[k] * n
    else:
        gn = g ** n
        fire[0] += burning[k] * hot_i[k] * g * (gn - 1.0) / (g - 1.0)
        second = (hot_v[k] + hot_i[k] * hot_i[k]) * g2 ** n
        hot_i[k] *= gn
        hot_v[k] = max(0.0, second - hot_i[k] * hot_i[k])
    hot_t[k] = t


@njit(cache=True)
def _drop(k, amount, hot_i, hot_v, i_safe, g, g2):
    """A drop on hotspot k, then that step's spread. Returns (P(it goes out), mean intensity after).

    The intensity before the drop, given the hotspot still burns, is taken as normal (hot_i, hot_v).
    The model's schedule puts it out when the mean after the drop is at or below I_safe; the
    chance it goes out is returned either way. A hotspot the schedule keeps burning carries on with
    its intensity conditioned on that (a normal truncated below at I_safe)."""
    y = hot_i[k] - amount
    sd = math.sqrt(hot_v[k])
    if sd == 0.0:
        if y <= i_safe:
            return 1.0, max(0.0, y)
        hot_i[k] = y * g
        hot_v[k] = y * y * (g2 - g * g)
        return 0.0, hot_i[k]
    alpha = (i_safe - y) / sd
    burning = max(1e-12, 0.5 * math.erfc(alpha / math.sqrt(2.0)))
    if y <= i_safe:
        return 1.0 - burning, max(0.0, y)
    lam = math.exp(-0.5 * alpha * alpha) / math.sqrt(2.0 * math.pi) / burning
    mean = y + sd * lam
    var = hot_v[k] * max(0.0, 1.0 + alpha * lam - lam * lam)
    second = (var + mean * mean) * g2
    hot_i[k] = mean * g
    hot_v[k] = max(0.0, second - hot_i[k] * hot_i[k])
    return 1.0 - burning, hot_i[k]


@njit(cache=True)
def _burning_mean(y, sd, i_safe):
    """E[Y | Y > I_safe] for Y normal (mean y, sd): a hotspot's intensity if a drop left it burning."""
    if sd == 0.0:
        return max(y, i_safe)
    alpha = (i_safe - y) / sd
    burning = max(1e-12, 0.5 * math.erfc(alpha / math.sqrt(2.0)))
    return y + sd * math.exp(-0.5 * alpha * alpha) / math.sqrt(2.0 * math.pi) / burning


@njit(cache=True)
def _sortie(p, h, k, water, now, dist, steps, via, is_source, scoop_full):
    """(step the hotspot would be out, km flown) of a sortie on hotspot k from point p at `now`."""
    if water > 0.0:
        return now + steps[p, h] + 1, dist[p, h]
    s = via[p, k]
    if s < 0:
        return NEVER, 0.0
    if is_source[p]:
        return now + scoop_full + steps[p, h] + 1, dist[p, h]
    return now + steps[p, s] + scoop_full + steps[s, h] + 1, dist[p, s] + dist[s, h]


@njit(cache=True)
def _expected_max(atom_t, atom_k, atom_p, k_n):
    """E[max_k T_k] for independent hotspots, each T_k given by atoms (step, hotspot, probability)
    whose probabilities sum to 1 per hotspot: the sum over steps x of x * dP(max <= x). Sorts the
    atoms in place (insertion: they come in time order but for the tail ones)."""
    for r in range(1, atom_t.shape[0]):
        t, k, p = atom_t[r], atom_k[r], atom_p[r]
        j = r - 1
        while j >= 0 and atom_t[j] > t:
            atom_t[j + 1], atom_k[j + 1], atom_p[j + 1] = atom_t[j], atom_k[j], atom_p[j]
            j -= 1
        atom_t[j + 1], atom_k[j + 1], atom_p[j + 1] = t, k, p
    cdf = np.zeros(k_n)
    zeros = k_n           # hotspots whose CDF is still 0
    prod = 1.0            # product of the CDFs that are not
    below = 0.0           # P(max <= previous step)
    expected = 0.0
    for j in range(atom_t.shape[0]):
        k = atom_k[j]
        if atom_p[j] > 0.0:
            if cdf[k] == 0.0:
                zeros -= 1
                cdf[k] = atom_p[j]
                prod *= cdf[k]
            else:
                prod *= (cdf[k] + atom_p[j]) / cdf[k]
                cdf[k] += atom_p[j]
        if j + 1 == atom_t.shape[0] or atom_t[j + 1] != atom_t[j]:  # all atoms at this step are in
            now = prod if zeros == 0 else 0.0
            expected += atom_t[j] * (now - below)
            below = now
    return expected


@njit(cache=True)
def _workspace(n, k_n, L, n_points):
    """Scratch arrays for `_play`, allocated once per population (allocation costs as much as a
    third of a plan's evaluation)."""
    n_atoms = n * (L + 2) + 2 * k_n
    n_flights = n * (3 * L + 4)
    return (np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(n, np.int64),
            np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(n, np.bool_), np.zeros(n), np.zeros(n),
            np.zeros(k_n), np.zeros(k_n), np.zeros(k_n, np.int64), np.zeros(k_n, np.int64), np.zeros(k_n),
            np.zeros(k_n), np.zeros(k_n), np.zeros(k_n, np.int64), np.zeros(k_n),
            np.zeros(n_atoms, np.int64), np.zeros(n_atoms, np.int64), np.zeros(n_atoms),
            np.zeros(n_flights, np.int64), np.zeros(n_flights), np.zeros(1), np.zeros(n, np.int64),
            np.zeros(n_points, np.int64), np.zeros(n_points, np.int64))


@njit(cache=True)
def _play(genes, L, prm, dist, steps, via, hot_point, hot_i0, is_source, uav_ready, uav_point, uav_fuel,
          uav_water, uav_home, uav_commit, uav_ok, uav_flying, xy, slot_point, uav_slot, uav_takeoff,
          base_last, base_count, ws, out, log):
    """Play one plan out; writes (time min, fire, fuel t, J) into `out`. `ws` is scratch space
    (`_workspace`). If `log` has rows, each macro-action is written there (step, uav, kind, target
    point, end step, fuel, water after)."""
    n = uav_ready.shape[0]
    k_n = hot_point.shape[0]
    step_km, fpk, reserve = prm[M_STEP_KM], prm[M_FUEL_PER_KM], prm[M_RESERVE]
    fuel_cap, water_cap, g, g2 = prm[M_FUEL_CAP], prm[M_WATER_CAP], prm[M_GROWTH], prm[M_GROWTH2]
    i_safe, horizon = prm[M_I_SAFE], int(prm[M_HORIZON])
    max_per_hot = int(prm[M_MAX_PER_HOT])
    takeoffs, src_ring2, hot_ring2 = int(prm[M_TAKEOFFS]), prm[M_SRC_RING2], prm[M_HOT_RING2]
    (tau, pt, commit, claim_hot, claim_end, ptr, idle, fuel, water, hot_i, hot_v, hot_t, out_time, burning,
     out_risk, out_fail_i, fix_t, fix_km, atom_t, atom_k, atom_p, fl_t, fl_d, fire, slot_of, last_off,
     n_off) = ws
    slot_of[:] = uav_slot
    last_off[:] = base_last
    n_off[:] = base_count
    tau[:] = uav_ready
    pt[:] = uav_point
    commit[:] = uav_commit
    claim_hot[:] = uav_commit                # a committed UAV holds its hotspot until its drop
    for i in range(n):
        claim_end[i] = uav_ready[i] + 1 if uav_commit[i] >= 0 else 0
        idle[i] = not uav_ok[i]
    ptr[:] = 0
    fuel[:] = uav_fuel
    water[:] = uav_water
    hot_i[:] = hot_i0
    hot_v[:] = 0.0  # the intensities now are known; spread adds variance as time passes
    hot_t[:] = 0
    out_time[:] = NEVER
    # each hotspot's out step as a distribution: atoms (step, hotspot, probability)
    burning[:] = 1.0                         # P(still burning), given the drops so far
    out_risk[:] = 0.0                        # P(the drop the schedule put it out with did not)
    out_fail_i[:] = 0.0                      # its mean intensity if so
    fix_t[:] = NEVER                         # if so: when the first later task on it would drop
    fix_km[:] = 0.0                          # and that sortie's flight
    n_atoms = 0
    scoop_full = int(math.ceil(water_cap / prm[M_SCOOP_PER_STEP]))
    n_out = 0
    all_out = NEVER
    fire[0] = 0.0
    n_fl = 0
    for i in range(n):  # flights under way now
        if uav_flying[i] > 0.0:
            fl_t[n_fl] = uav_takeoff[i]
            fl_d[n_fl] = uav_flying[i]
            n_fl += 1
    n_log = 0
    while True:
        i = -1
        now = NEVER
        for j in range(n):
            if not idle[j] and tau[j] < now:
                now = tau[j]
                i = j
        if i < 0 or now >= horizon or now >= all_out:
            break
        kind = -1
        target = -1
        if commit[i] >= 0:  # the drop that ends its sortie
            k = commit[i]
            if now < out_time[k]:
                _advance(k, now, hot_i, hot_v, hot_t, out_time, fire, g, g2, burning)
                p_out, after = _drop(k, prm[M_ETA] * water[i], hot_i, hot_v, i_safe, g, g2)
                atom_t[n_atoms], atom_k[n_atoms], atom_p[n_atoms] = now + 1, k, burning[k] * p_out
                n_atoms += 1
                if after <= i_safe:  # out, by the schedule
                    out_risk[k] = burning[k] * (1.0 - p_out)
                    out_fail_i[k] = _burning_mean(hot_i[k] - prm[M_ETA] * water[i], math.sqrt(hot_v[k]), i_safe)
                    burning[k] = 0.0
                    out_time[k] = now + 1
                    n_out += 1
                    if n_out == k_n:
                        all_out = now + 1
                    fire[0] += after
                else:
                    burning[k] *= 1.0 - p_out
                    fire[0] += burning[k] * after
                hot_i[k] = after
                hot_t[k] = now + 1
                water[i] = 0.0
                kind, target = C.DROP, hot_point[k]
                tau[i] = now + 1
            # else: it went out under a second holder (max_uavs_per_hotspot > 1): decide again now,
            # water aboard (the model does not redirect the flight mid-air as the simulator may)
            commit[i] = -1
        else:
            k = -1
            while ptr[i] < L:
                gene = genes[i * L + ptr[i]]
                if gene > 0 and out_time[gene - 1] > now:
                    k = gene - 1
                    break
                if gene > 0 and fix_t[gene - 1] == NEVER and out_risk[gene - 1] > 0.0:
                    # a task skipped because the model has its hotspot out: had the last drop not
                    # done it, this sortie would have (decisions come in time order: the first
                    # such skip is the earliest)
                    fix_t[gene - 1], fix_km[gene - 1] = _sortie(pt[i], hot_point[gene - 1], gene - 1, water[i],
                                                                now, dist, steps, via, is_source, scoop_full)
                ptr[i] += 1
            if k < 0:
                idle[i] = True  # no task left: it holds where it is
                continue
            h, home, p = hot_point[k], uav_home[i], pt[i]
            usable = fuel[i] - reserve + FUEL_TOL
            if water[i] > 0.0:
                if fpk * (dist[p, h] + hot_ring2 + dist[h, home]) > usable:
                    if p == home:
                        ptr[i] += 1  # not even a sortie from base reaches it
                        continue
                    kind, target = C.RETURN, home
                else:
                    held, free_at = 0, NEVER
                    for j in range(n):
                        if j != i and claim_hot[j] == k and claim_end[j] > now:
                            held += 1
                            free_at = min(free_at, claim_end[j])
                    if held >= max_per_hot:
                        tau[i] = free_at  # wait where it is until the holder has dropped
                        continue
                    kind, target = C.GOTO_HOTSPOT, h
                    ptr[i] += 1
                    commit[i] = k
                    claim_hot[i] = k
            elif is_source[p]:
                kind, target = C.SCOOP, p
            else:
                s = via[p, k]
                if s < 0:
                    ptr[i] += 1
                    continue
                if fpk * (dist[p, s] + src_ring2 + dist[s, h] + dist[h, home]) > usable:
                    if p == home:
                        ptr[i] += 1
                        continue
                    kind, target = C.RETURN, home
                else:
                    kind, target = C.GOTO_WATER, s
                    # the free holding slot nearest to it (straight km, lower slot on a tie), as the
                    # simulator chooses; none free: the source point
                    best = np.inf
                    for q in range(slot_point.shape[1]):
                        c = slot_point[s, q]
                        if c < 0:
                            continue
                        taken = False
                        for j in range(n):
                            if j != i and slot_of[j] == c:
                                taken = True
                        if taken:
                            continue
                        d = math.hypot(xy[c, 0] - xy[p, 0], xy[c, 1] - xy[p, 1])
                        if d < best:
                            best = d
                            target = c
            if kind == C.GOTO_WATER:
                slot_of[i] = target if target != s else -1
            elif kind == C.GOTO_HOTSPOT or kind == C.RETURN:
                slot_of[i] = -1  # its source slot is free again
            if kind == C.SCOOP:
                tau[i] = now + int(math.ceil((water_cap - water[i]) / prm[M_SCOOP_PER_STEP]))
                water[i] = water_cap
            else:  # a flight
                off = now  # from its base: in the base's next free take-off slot
                if takeoffs > 0 and p == home:
                    if last_off[home] < now:
                        last_off[home], n_off[home] = now, 1
                    elif n_off[home] < takeoffs:
                        n_off[home] += 1
                    else:
                        last_off[home], n_off[home] = last_off[home] + 1, 1
                    off = last_off[home]
                d = dist[p, target]
                fl_t[n_fl] = off
                fl_d[n_fl] = d
                n_fl += 1
                fuel[i] -= fpk * d
                tau[i] = off + steps[p, target]
                if kind == C.GOTO_HOTSPOT:
                    claim_end[i] = tau[i] + 1  # held until its drop
                pt[i] = target
                if kind == C.RETURN:
                    fuel[i] = fuel_cap
        if n_log < log.shape[0] and kind >= 0:
            log[n_log, LOG_STEP] = now
            log[n_log, LOG_UAV] = i
            log[n_log, LOG_KIND] = kind
            log[n_log, LOG_TARGET] = target
            log[n_log, LOG_END] = tau[i]
            log[n_log, LOG_FUEL_AFTER] = fuel[i]
            log[n_log, LOG_WATER_AFTER] = water[i]
            n_log += 1
    t_end = all_out if all_out <= horizon else horizon
    for k in range(k_n):
        _advance(k, t_end, hot_i, hot_v, hot_t, out_time, fire, g, g2, burning)
    fuel_used = 0.0
    for f in range(n_fl):
        if fl_t[f] < t_end:
            fuel_used += fpk * min(fl_d[f], (t_end - fl_t[f]) * step_km)
    # The tail of each hotspot's distribution: where the drop the schedule put it out with did not
    # (chance out_risk), it burns on until the first later task on it drops (fix_t; the horizon if
    # none), which costs that sortie's fuel and the fire meanwhile; a hotspot the schedule never
    # puts out ends at the horizon. (All exact with spread off: every chance is then 0 or 1.)
    for k in range(k_n):
        if out_time[k] == NEVER:
            atom_t[n_atoms], atom_k[n_atoms], atom_p[n_atoms] = horizon, k, burning[k]
            n_atoms += 1
        elif out_risk[k] > 0.0:
            fixed = min(horizon, fix_t[k])
            atom_t[n_atoms], atom_k[n_atoms], atom_p[n_atoms] = fixed, k, out_risk[k]
            n_atoms += 1
            n = fixed - out_time[k]
            if n > 0:
                grown = n if g == 1.0 else g * (g ** n - 1.0) / (g - 1.0)
                fire[0] += out_risk[k] * out_fail_i[k] * grown
            fuel_used += out_risk[k] * fpk * fix_km[k]
    t_expected = _expected_max(atom_t[:n_atoms], atom_k[:n_atoms], atom_p[:n_atoms], k_n) if k_n > 0 else 0.0
    dt_min = prm[M_DT_MIN]
    out[R_TIME_MIN] = t_expected * dt_min
    out[R_FIRE] = (fire[0] + prm[M_RESIDUAL] * t_expected) * dt_min / prm[M_NORM]
    out[R_FUEL_T] = fuel_used / 1000.0
    out[R_J] = prm[M_W_TIME] * out[R_TIME_MIN] + prm[M_W_FIRE] * out[R_FIRE] + prm[M_W_COST] * out[R_FUEL_T]
    return n_log


@njit(cache=True)
def evaluate_population(pop, L, prm, dist, steps, via, hot_point, hot_i0, is_source, uav_ready, uav_point,
                        uav_fuel, uav_water, uav_home, uav_commit, uav_ok, uav_flying, xy, slot_point, uav_slot,
                        uav_takeoff, base_last, base_count, out):
    """Score every plan of `pop` (P, N * L) into `out` (P, 4): time, fire, fuel, J."""
    no_log = np.zeros((0, 7))
    ws = _workspace(uav_ready.shape[0], hot_point.shape[0], L, dist.shape[0])
    for q in range(pop.shape[0]):
        _play(pop[q], L, prm, dist, steps, via, hot_point, hot_i0, is_source, uav_ready, uav_point, uav_fuel,
              uav_water, uav_home, uav_commit, uav_ok, uav_flying, xy, slot_point, uav_slot, uav_takeoff,
              base_last, base_count, ws, out[q], no_log)


def _args(inst: PlanInstance):
    return (inst.prm, inst.dist, inst.steps, inst.via, inst.hot_point, inst.hot_i, inst.is_source,
            inst.uav_ready, inst.uav_point, inst.uav_fuel, inst.uav_water, inst.uav_home, inst.uav_commit,
            inst.uav_ok, inst.uav_flying, inst.xy, inst.slot_point, inst.uav_slot, inst.uav_takeoff,
            inst.base_last, inst.base_count)


def plan_costs(inst: PlanInstance, pop: np.ndarray, L: int) -> np.ndarray:
    """(P, 4) time (min), fire, fuel (t) and J of each plan over the horizon."""
    pop = np.ascontiguousarray(pop, np.int64).reshape(len(pop), -1)
    out = np.zeros((len(pop), 4))
    evaluate_population(pop, L, *_args(inst), out)
    return out


def plan_schedule(inst: PlanInstance, genes: np.ndarray, L: int) -> tuple[np.ndarray, np.ndarray]:
    """One plan's cost and the macro-actions the model plays out (rows of LOG_* columns)."""
    genes = np.ascontiguousarray(genes, np.int64).ravel()
    log = np.zeros((len(inst.uav_ready) * (4 * L + 4), 7))
    out = np.zeros(4)
    n = _play(genes, L, *_args(inst), _workspace(len(inst.uav_ready), len(inst.hot_ids), L, len(inst.xy)), out, log)
    return out, log[:n]


@njit(cache=True)
def km(ax, ay, bx, by):
    """Straight-line km, computed as `point_distances` does (so executor and model agree to the bit)."""
    return math.hypot(bx - ax, by - ay)


class PlanExecutor:
    """Flies each UAV's task list in the simulator by the rules the model plays (module docstring).

    `tasks[b][i]` is UAV i's remaining hotspots (simulator indices) in environment b; a task is
    consumed when its UAV takes off for the hotspot, or when its hotspot is found out, or when no
    sortie from base can afford it. The flight to a hotspot ends with the drop whatever the plan
    says next (macro-actions run to completion). Commands are decided from the state at the start
    of the step, in UAV index order, counting the hotspots claimed earlier in the same step."""

    def __init__(self):
        self.tasks: dict[int, list[list[int]]] = {}

    def set_plan(self, b: int, tasks: list[list[int]]) -> None:
        self.tasks[b] = [list(t) for t in tasks]

    def commands(self, sim: C.FireFightSim, b: int) -> np.ndarray:
        prm = sim.params
        uf, ui, hf, hi = sim.uf[b], sim.ui[b], sim.hf[b], sim.hi[b]
        active = (hi[:, C.PRESENT] != 0) & (hf[:, C.INTENSITY] > prm[C.P_I_SAFE])
        held = np.zeros(sim.n_hotspots, np.int64)  # claims as the simulator counts them, plus this step's
        for j in range(sim.n_uav):
            if ui[j, C.TASK] == C.GOTO_HOTSPOT:
                held[ui[j, C.TARGET]] += 1
        usable_src = np.flatnonzero(sim.sf[b, :, 2] >= prm[C.P_Q_THRESH])
        plan = self.tasks.get(b, [[] for _ in range(sim.n_uav)])
        cmd = np.empty((sim.n_uav, 2), np.int64)
        cmd[:, 0], cmd[:, 1] = C.CONTINUE, 0
        for i in range(sim.n_uav):
            if ui[i, C.FAILED] or (ui[i, C.TASK] >= 0 and not ui[i, C.DONE]
                                   and not C.interruptible(b, i, prm, sim.ui, sim.hf)):
                continue  # failed (flying home, repairing) or mid macro-action
            water = uf[i, C.WATER]
            if (ui[i, C.TASK] == C.GOTO_HOTSPOT and ui[i, C.AT_HOT] == ui[i, C.TARGET] and water > 0
                    and active[ui[i, C.TARGET]]):
                cmd[i] = C.DROP, 0  # the sortie ends with its drop
                continue
            cmd[i] = self._next(sim, b, i, plan[i], active, held, usable_src)
        return cmd

    def _next(self, sim, b, i, tasks, active, held, usable_src) -> tuple[int, int]:
        prm = sim.params
        uf, ui = sim.uf[b], sim.ui[b]
        water, home = uf[i, C.WATER], ui[i, C.HOME]
        usable = uf[i, C.FUEL] - prm[C.P_RESERVE] + FUEL_TOL
        fpk = prm[C.P_FUEL_PER_KM]
        at_base = ui[i, C.AT_BASE] != 0
        src0, hot0 = sim.n_bases, sim.n_bases + sim.n_sources
        while tasks:
            k = tasks[0]
            if not active[k]:
                tasks.pop(0)  # already out
                continue
            h = hot0 + k
            if water > 0:
                hot_ring = 2.0 * prm[C.P_HOT_RING_KM]  # the sortie fuel rule's bound on the slot there and back
                if fpk * (self._from_uav(sim, b, i, h) + hot_ring + self._between(sim, b, h, home)) > usable:
                    if at_base:
                        tasks.pop(0)  # not even a sortie from base reaches it
                        continue
                    return C.RETURN, 0
                if held[k] >= prm[C.P_MAX_PER_HOT]:
                    return C.CONTINUE, 0  # another UAV holds it: wait here
                held[k] += 1
                tasks.pop(0)
                return C.GOTO_HOTSPOT, k
            if ui[i, C.AT_SOURCE] >= 0:
                return C.SCOOP, 0
            best, s_best = np.inf, -1
            for s in usable_src:
                d = self._from_uav(sim, b, i, src0 + s) + self._between(sim, b, src0 + s, h)
                if d < best:
                    best, s_best = d, s
            if s_best < 0:
                tasks.pop(0)
                continue
            src = src0 + s_best
            # the holding slot is within the ring radius R of the source: 2 R covers it there and on
            need = (self._from_uav(sim, b, i, src) + 2.0 * prm[C.P_SRC_RING_KM] + self._between(sim, b, src, h)
                    + self._between(sim, b, h, home))
            if fpk * need > usable:
                if at_base:
                    tasks.pop(0)
                    continue
                return C.RETURN, 0
            return C.GOTO_WATER, int(s_best)
        return C.CONTINUE, 0  # no task left: hold

    @staticmethod
    def _from_uav(sim, b, i, site) -> float:
        """km UAV i flies from where it is to a site, in the environment's flight mode."""
        if sim.ei[b, C.PLANNED]:
            tmp = np.zeros((sim.wp.shape[2], 2))
            return C.plan(b, i, site, sim.uf, sim.ui, sim.ei, sim.geo, tmp)[0]
        x, y = sim.uf[b, i, C.UX], sim.uf[b, i, C.UY]
        return km(x, y, sim.sites[b, site, 0], sim.sites[b, site, 1])

    @staticmethod
    def _between(sim, b, a, c) -> float:
        if sim.ei[b, C.PLANNED]:
            return sim.site_dist[b, a, c]
        return km(sim.sites[b, a, 0], sim.sites[b, a, 1], sim.sites[b, c, 0], sim.sites[b, c, 1])


class ReplanningPolicy:
    """The frame the GA and the optimiser share: a sim-level policy, `policy(sim) -> commands
    (B, N, 2)`, that replans every `decision_steps` steps (`decide(sim, b)`, which sets the
    executor's plan) and flies the plan with `PlanExecutor` in between. Each decision is timed
    (`decision_times`; those right after a new-hotspot arrival also in `replan_times`, for the
    latency bench). `new_episode(b)` is where a subclass clears its per-environment state."""

    def __init__(self, name: str, decision_steps: int):
        self.name = name
        self.decision_steps = decision_steps
        self.executor = PlanExecutor()
        self.decision_times: list[float] = []   # seconds per decision (model set-up + planning + decoding)
        self.replan_times: list[float] = []     # decisions right after a new-hotspot arrival

    def __call__(self, sim: C.FireFightSim) -> np.ndarray:
        cmd = sim.idle_commands()
        for b in range(sim.batch_size):
            if sim.ei[b, C.ENV_DONE]:
                continue
            t = int(sim.ei[b, C.T])
            if t == 0:  # a new episode in this environment
                self.executor.set_plan(b, [[] for _ in range(sim.n_uav)])
                self.new_episode(b)
            if t % self.decision_steps == 0:
                timed_decision(self, sim, b, t)
            cmd[b] = self.executor.commands(sim, b)
        return cmd

    def new_episode(self, b: int) -> None:
        pass

    def decide(self, sim: C.FireFightSim, b: int) -> None:
        raise NotImplementedError


def fly_plan(sim: C.FireFightSim, b: int, tasks: list[list[int]], horizon_min: float) -> np.ndarray:
    """Fly a fixed plan in the simulator from its current state, with no replanning, until every
    hotspot is out or the horizon ends; returns what the episode accrued in that window, in the
    model's columns (time min, fire, fuel t, J). Every other environment of `sim` idles."""
    prm, sc = sim.params, sim.scenario
    t0 = int(sim.ei[b, C.T])
    sum0, fuel0 = sim.ef[b, C.SUM_I], sim.ef[b, C.FUEL_TOTAL]
    end = t0 + round(horizon_min * 60 / prm[C.P_DT])
    executor = PlanExecutor()
    executor.set_plan(b, tasks)
    cmd = sim.idle_commands()
    while not sim.ei[b, C.ENV_DONE] and sim.ei[b, C.T] < end:
        cmd[b] = executor.commands(sim, b)
        sim.step(cmd)
    out = np.zeros(4)
    dt_min = prm[C.P_DT] / 60.0
    out[R_TIME_MIN] = (sim.ei[b, C.T] - t0) * dt_min
    out[R_FIRE] = (sim.ef[b, C.SUM_I] - sum0) * dt_min / max(1.0, sim.ef[b, C.INIT_I])
    out[R_FUEL_T] = (sim.ef[b, C.FUEL_TOTAL] - fuel0) / 1000.0
    w = sc.objective
    out[R_J] = w.w_time * out[R_TIME_MIN] + w.w_fire * out[R_FIRE] + w.w_cost * out[R_FUEL_T]
    return out
