"""FireFightSim: the batched simulator core (no ROS, no agents).

State is struct-of-arrays over a batch of environments (one environment is a batch of 1); the step
is one numba kernel looping over environments, so a batch and single runs of the same seeds are
bit-identical. Per step (dt = 10 s), for every environment that is not done:

  1. each UAV's command is validated (refused with a reason, or it replaces the running
     macro-action; "continue" and re-issuing the running macro-action both continue it);
  2. each UAV executes one step of its macro-action: fly (planned or direct), scoop, drop, return;
  3. fire spread on every active hotspot (drops were applied first, paper §2.4);
  4. the clock advances; scheduled hotspots appear, scheduled failures strike, wind is redrawn;
  5. events (E_t) are detected, metrics accumulate, the episode ends when no hotspot is active or
     at the step limit.

Every exogenous draw comes from the seed alone (layout at reset, `sim_node.rng` per step), so two
policies on one seed face the identical instance.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numba import njit

from firefight_msgs_json.messages import UAV_STATUS_MAX, UAV_STATUS_NAMES
from sim_node import geometry, rng
from sim_node.layout import ZONE_VERTICES, Layout, sample_layout
from sim_node.scenario import Scenario

# --- macro-actions (docs/assumptions.md, 'Macro-actions'; commands are (kind, target) per UAV) ---
CONTINUE = -1
GOTO_WATER = 0   # target: water source index
SCOOP = 1
GOTO_HOTSPOT = 2  # target: hotspot index
DROP = 3
RETURN = 4
MACRO_NAMES = ("goto_water", "scoop", "goto_hotspot", "drop", "return")

# --- refusal reasons ---------------------------------------------------------------------------
ACCEPTED = 0
REFUSAL_NAMES = (
    "accepted", "unknown_command", "uav_failed", "uav_repairing", "bad_target", "source_unusable",
    "not_at_source", "tank_full", "no_water", "not_at_hotspot", "hotspot_inactive", "hotspot_taken",
    "fuel_reserve", "no_path", "busy",
)
(R_UNKNOWN, R_FAILED, R_REPAIRING, R_BAD_TARGET, R_SOURCE_UNUSABLE, R_NOT_AT_SOURCE, R_TANK_FULL,
 R_NO_WATER, R_NOT_AT_HOTSPOT, R_HOTSPOT_INACTIVE, R_HOTSPOT_TAKEN, R_FUEL, R_NO_PATH,
 R_BUSY) = range(1, 15)
N_REASONS = len(REFUSAL_NAMES)

# --- UAV status codes (ordered mission phases, as the CCA observes them; the table is the
# messages' own, firefight_msgs_json.messages.UAV_STATUS_NAMES) ------------------------------------
STATUS_NAMES = UAV_STATUS_NAMES
STATUS_MAX = UAV_STATUS_MAX  # observations normalise a status code by this (status / STATUS_MAX)
(ST_STANDBY, ST_WAITING_TAKEOFF, ST_TO_WATER, ST_SCOOPING, ST_TO_HOTSPOT, ST_AT_HOTSPOT, ST_RETURNING,
 ST_HOLDING, ST_FAILED, ST_REPAIRING) = range(len(STATUS_NAMES))

# --- event causes (paper §4.4; docs/assumptions.md, 'Events') ----------------------------------
EVENT_NAMES = ("new_hotspot", "uav_failure", "low_fuel", "spread_rate")
EV_NEW, EV_FAIL, EV_FUEL, EV_RATE = range(4)

# --- field indices of the packed arrays --------------------------------------------------------
# UAV floats (B, N, .)
UX, UY, FUEL, WATER, UAV_FUEL_USED = range(5)
UF_LEN = 5
# UAV ints (B, N, .). READY_STEP: the step a flight from the base was accepted (take-off order);
# SLOT_SITE, SLOT: the site of the running macro-action and the holding slot taken there
# (-1 none: the site point, shared; a hotspot's slot 0 is its point, every other slot is on a ring)
(HOME, TASK, TARGET, DONE, FAILED, REPAIR_LEFT, AT_BASE, AT_SOURCE, AT_HOT, IN_NOFLY, FUEL_ARMED,
 WP_N, WP_I, STATUS, UAV_DROPS, READY_STEP, SLOT_SITE, SLOT) = range(18)
UI_LEN = 18
# hotspot floats (B, H, .)
HX, HY, INTENSITY, BURNED, I_APPEAR = range(5)
# hotspot ints (B, H, .)
PRIORITY, APPEAR_STEP, FIRST_DROP, PRESENT = range(4)
# env floats (B, .)
(WIND, WIND_DIR, FUEL_TOTAL, WATER_DROPPED, SUM_I, DENOM_I, INIT_I, LANDING_FUEL_MIN,
 AGG_I, SEP_EXPOSURE_S, SEP_MIN_KM) = range(11)
EF_LEN = 11
# env ints (B, .)
(SEED, T, ENV_DONE, TIMED_OUT, PLANNED, DROPS, EFFECTIVE, SEP_CONFLICTS, NOFLY_ENTRIES, IDLE_STEPS,
 OP_STEPS, ARRIVALS, FAILURES, EVENT_STEPS, EVENT_NOW, RATE_ARMED, LANDINGS, N_POLY, N_NODES,
 N_ACTIVE, N_BASES, N_SOURCES) = range(22)
N_CAUSES = 4
EV_STEP = 22    # EV_STEP + cause: 1 when that cause fired in the last step
EV_TOTAL = 26   # EV_TOTAL + cause: how often it fired in the episode
ARRIVALS_SKIPPED = 30  # arrivals that found no unused hotspot slot
EI_LEN = 31
# per-step outputs, UAV ints (B, N, .): what happened to each UAV in the last step (SO_SEP:
# separation conflicts (encounters) of this UAV that began in the step)
SO_REFUSED, SO_DROP_HOT, SO_SCOOPED, SO_LOW_FUEL, SO_NOFLY, SO_SEP, SO_LANDED, SO_FAILED = range(8)
# per-step outputs, UAV floats (B, N, .)
SOF_FUEL, SOF_DIST = range(2)

# --- scalar parameters, packed once from the scenario -------------------------------------------
(P_DT, P_STEP_KM, P_FUEL_PER_KM, P_FUEL_CAP, P_WATER_CAP, P_RESERVE, P_SCOOP, P_Q_THRESH, P_I_SAFE,
 P_ETA, P_SPREAD_P, P_GROWTH, P_BURN, P_SPREAD_ON, P_SEP, P_FAIL_P, P_REPAIR_STEPS, P_LOW_FUEL,
 P_NEW_HOT_I, P_RATE, P_RATE_WINDOW, P_WIND_MEAN, P_WIND_FLUCT, P_WIND_CHANGE, P_WIND_DIR,
 P_WIND_JIT, P_CELL_KM, P_MAX_PER_HOT, P_STEP_LIMIT, P_P_BASE, P_P_WIND, P_P_SLOPE, P_P_MAX,
 P_SLOPE, P_PER_HOT_BY_I, P_SLOT_CAP, P_TAKEOFFS, P_SRC_SLOTS, P_HOT_SLOTS, P_SRC_RING_KM,
 P_HOT_RING_KM) = range(41)
N_PARAMS = 41
FUEL_TOL = 1e-6  # kg; rounding slack in the sortie fuel rule
ARRIVE_TOL_KM = 1e-9


class Geo(NamedTuple):
    """One batch's airspace and site path tables, passed to the kernels as one argument (numba
    takes a named tuple and reads its fields by name). Sites are the NF fixed sites (bases, then
    sources, then hotspots) and then the holding slots off their site points (docs/simulator.md,
    'Separation'): a UAV at a slot flies from the tables like one at a site."""
    infl: np.ndarray        # (B, P, V, 2) no-fly polygons inflated by one cell
    poly_n: np.ndarray      # (B, P) vertices per polygon
    nodes: np.ndarray       # (B, NN, 2) visibility-graph nodes (inflated vertices)
    node_ok: np.ndarray     # (B, NN) node usable (not inside another polygon)
    gdist: np.ndarray       # (B, NN, NN) shortest node-to-node distance
    gnxt: np.ndarray        # (B, NN, NN) next node on that path
    sites: np.ndarray       # (B, NS, 2) site positions
    site_see: np.ndarray    # (B, NS, NN) site sees node (distance, inf if not)
    site_node: np.ndarray   # (B, NS, NN) site -> node -> ... shortest distance
    site_first: np.ndarray  # (B, NS, NN) first node on that path
    site_dist: np.ndarray   # (B, NS, NS) shortest flight distance between sites
    site_clear: np.ndarray  # (B, NS, NS) the straight line between two sites is clear
    slot_site: np.ndarray   # (B, NF, NSLOT) site index of holding slot q of fixed site s (-1 none)
    slot_ok: np.ndarray     # (B, NF, NSLOT) the slot exists and the line from its site to it is clear


def slot_sites(n_bases: int, n_src: int, n_hot: int, n_src_slots: int, n_hot_slots: int) -> np.ndarray:
    """Site index of each holding slot (NF, NSLOT), -1 where there is none. A water source's slots
    all lie on a ring around it (none at its centre: a UAV bound there would pass between two held
    ring slots 1.1 km apart); a hotspot's slot 0 is the hotspot itself, its others on a ring. The
    slots off the site points follow the NF fixed sites in the site tables, sources' first."""
    nf = n_bases + n_src + n_hot
    table = np.full((nf, max(1, n_src_slots, n_hot_slots)), -1, np.int64)
    nxt = nf
    for s in range(n_bases, n_bases + n_src):
        for q in range(n_src_slots):
            table[s, q] = nxt
            nxt += 1
    for k in range(n_bases + n_src, nf):
        for q in range(n_hot_slots):
            if q == 0:
                table[k, q] = k
            else:
                table[k, q] = nxt
                nxt += 1
    return table


def source_slots(sc: Scenario) -> int:
    """Holding slots at a water source: one per UAV, so every UAV can scoop and hold there at once
    (docs/assumptions.md, 'Separation'); none when slots are off."""
    return sc.n_uavs if sc.safety.slot_spacing_km > 0 else 0


def hotspot_slots(sc: Scenario) -> int:
    """Holding slots over a hotspot: one per UAV that may hold it at once (`hotspot_limit`). Under
    the by-intensity rule that is the limit at the largest start or arrival intensity; a hotspot
    that spread has grown past it may take more UAVs than slots, and those share its point (the
    separation count shows it)."""
    if sc.safety.slot_spacing_km <= 0:
        return 0
    h = sc.hotspots
    if h.uavs_per_hotspot_rule == "fixed":
        return h.max_uavs_per_hotspot
    top = max(h.intensity_initial[1], h.intensity_arrival[1])
    need = math.ceil((top - h.safe_intensity) / (sc.fire.drop_effectiveness * sc.uav.water_capacity_kg))
    return min(sc.n_uavs, max(1, need))


def slot_offsets(n: int, spacing: float, centre: bool) -> tuple[np.ndarray, float]:
    """Offsets (n, 2) of n holding slots from their site, and the ring radius R. With `centre`,
    slot 0 is the site point and the others lie evenly on a ring at least `spacing` from it;
    without, all n lie on the ring. Neighbours on the ring are at least `spacing` apart
    (chord 2 R sin(pi / ring) >= spacing)."""
    off = np.zeros((max(n, 1), 2))
    first = 1 if centre else 0
    ring = n - first
    if ring <= 0 or spacing <= 0:
        return off, 0.0
    radius = spacing / (2.0 * math.sin(math.pi / ring)) if ring >= 2 else 0.0
    if centre:
        radius = max(radius, spacing)
    elif ring == 1:
        radius = 0.0  # one slot and no centre slot: the site point itself
    for q in range(first, n):
        a = 2.0 * math.pi * (q - first) / ring
        off[q] = radius * math.cos(a), radius * math.sin(a)
    return off, radius


class Separation(NamedTuple):
    """The separation counter's arrays (docs/simulator.md, 'Separation'), one argument for the
    kernel. `pair_in` is state (the pair was within D_safe, both airborne, at the end of the last
    step); the rest is rewritten every step. Pairs are stored at [i, j] with i < j."""
    track: np.ndarray      # (B, N, TL, 3) this step's breakpoints (time s, x, y); [0] = the start
    track_n: np.ndarray    # (B, N) breakpoints in use
    air_to: np.ndarray     # (B, N) airborne from the step start until this time (s); -1 not airborne
    pair_in: np.ndarray    # (B, N, N) int: in an encounter at the end of the last step
    pair_new: np.ndarray   # (B, N, N) int: encounters that began in the last step
    pair_xy: np.ndarray    # (B, N, N, 2) where the first of them began (midpoint of the two UAVs)
    pair_min: np.ndarray   # (B, N, N) closest approach (km) within D_safe in the last step, inf if none
    pair_exp: np.ndarray   # (B, N, N) seconds within D_safe in the last step


def pack_params(sc: Scenario) -> np.ndarray:
    p = np.zeros(N_PARAMS)
    u, f, w = sc.uav, sc.fire, sc.wind
    dt = sc.time.dt_s
    p[P_DT] = dt
    p[P_STEP_KM] = u.cruise_speed_kmh * dt / 3600.0
    p[P_FUEL_PER_KM] = u.fuel_per_km_kg
    p[P_FUEL_CAP] = u.fuel_capacity_kg
    p[P_WATER_CAP] = u.water_capacity_kg
    p[P_RESERVE] = u.fuel_reserve_kg
    p[P_SCOOP] = u.scoop_rate_kg_s
    p[P_Q_THRESH] = sc.water.quality_threshold
    p[P_I_SAFE] = sc.hotspots.safe_intensity
    p[P_ETA] = f.drop_effectiveness
    p[P_GROWTH] = f.growth
    p[P_BURN] = f.burn_km2
    p[P_SPREAD_ON] = 1.0 if f.spread else 0.0
    p[P_P_BASE], p[P_P_WIND], p[P_P_SLOPE], p[P_P_MAX] = f.p_base, f.p_wind_per_mps, f.p_slope, f.p_max
    p[P_SLOPE] = f.slope_deg
    p[P_SEP] = sc.safety.separation_km
    p[P_TAKEOFFS] = sc.safety.takeoffs_per_base_per_step
    p[P_SRC_SLOTS] = source_slots(sc)
    p[P_HOT_SLOTS] = hotspot_slots(sc)
    # the ring radius bounds every slot's distance from its site: the sortie fuel rule adds it twice
    p[P_SRC_RING_KM] = slot_offsets(source_slots(sc), sc.safety.slot_spacing_km, False)[1]
    p[P_HOT_RING_KM] = slot_offsets(hotspot_slots(sc), sc.safety.slot_spacing_km, True)[1]
    # per-step hazard equivalent to the per-10-min failure probability
    p[P_FAIL_P] = 1.0 - (1.0 - u.failure_prob_per_10min) ** (dt / 600.0)
    p[P_REPAIR_STEPS] = round(u.repair_min * 60 / dt)
    p[P_LOW_FUEL] = sc.events.low_fuel_ratio
    p[P_NEW_HOT_I] = sc.events.new_hotspot_intensity
    p[P_RATE] = sc.events.spread_growth_ratio
    p[P_RATE_WINDOW] = max(1, round(sc.events.spread_growth_window_min * 60 / dt))
    p[P_WIND_MEAN], p[P_WIND_FLUCT] = w.mean_mps, w.fluctuation_mps
    p[P_WIND_CHANGE] = max(1, round(w.change_min * 60 / dt))
    p[P_WIND_DIR], p[P_WIND_JIT] = w.direction_deg, w.direction_jitter_deg
    p[P_CELL_KM] = sc.map.cell_m / 1000.0
    p[P_MAX_PER_HOT] = sc.hotspots.max_uavs_per_hotspot
    p[P_PER_HOT_BY_I] = 1.0 if sc.hotspots.uavs_per_hotspot_rule == "by_intensity" else 0.0
    p[P_SLOT_CAP] = sc.hotspots.slot_capacity
    p[P_STEP_LIMIT] = sc.step_limit
    return p


@njit(cache=True)
def spread_probability(wind_mps, slope_deg, p_base, p_wind, p_slope, p_max):
    """Paper §2.4: p = clip(p_base + p_wind*v + p_slope*clip(slope/90, 0, 1), 0, p_max)."""
    s = min(1.0, max(0.0, slope_deg / 90.0))
    return min(p_max, max(0.0, p_base + p_wind * wind_mps + p_slope * s))


@njit(cache=True)
def _wind(seed, t, prm):
    k = t // int(prm[P_WIND_CHANGE])
    u = rng.uniform(seed, rng.STREAM_WIND, k, 0)
    v = rng.uniform(seed, rng.STREAM_WIND_DIR, k, 0)
    speed = max(0.0, prm[P_WIND_MEAN] + prm[P_WIND_FLUCT] * (2.0 * u - 1.0))
    direction = (prm[P_WIND_DIR] + prm[P_WIND_JIT] * (2.0 * v - 1.0)) % 360.0
    return speed, direction


@njit(cache=True)
def site_of(b, i, ui, geo, n_bases, n_src):
    """The site UAV i is at (index into the site tables: a fixed site, or the holding slot it
    holds there), or -1 when between sites."""
    if ui[b, i, AT_BASE] != 0:
        return ui[b, i, HOME]
    site = -1
    if ui[b, i, AT_SOURCE] >= 0:
        site = n_bases + ui[b, i, AT_SOURCE]
    elif ui[b, i, AT_HOT] >= 0:
        site = n_bases + n_src + ui[b, i, AT_HOT]
    if site >= 0 and ui[b, i, SLOT] >= 0:
        return geo.slot_site[b, site, ui[b, i, SLOT]]
    return site


@njit(cache=True)
def plan(b, i, target_site, uf, ui, ei, geo, out_wp):
    """UAV i's flight to a site in this environment's mode: waypoints into out_wp, (length, count).

    Sites are bases, then sources, then hotspots. From a site the tables built at reset answer;
    from mid-air (an interrupted flight, a failure) the visibility graph is queried."""
    sites = geo.sites
    tx = sites[b, target_site, 0]
    ty = sites[b, target_site, 1]
    x = uf[b, i, UX]
    y = uf[b, i, UY]
    if ei[b, PLANNED] == 0:
        out_wp[0, 0] = tx
        out_wp[0, 1] = ty
        return math.hypot(tx - x, ty - y), 1
    a = site_of(b, i, ui, geo, ei[b, N_BASES], ei[b, N_SOURCES])
    if a >= 0:
        return geometry.site_path(a, target_site, sites[b], geo.nodes[b], ei[b, N_NODES], geo.gnxt[b],
                                  geo.site_see[b], geo.site_node[b], geo.site_first[b],
                                  geo.site_dist[b], geo.site_clear[b], out_wp)
    return geometry.shortest_path(x, y, tx, ty, geo.infl[b], geo.poly_n[b], ei[b, N_POLY], geo.nodes[b],
                                  geo.node_ok[b], ei[b, N_NODES], geo.gdist[b], geo.gnxt[b], out_wp)


@njit(cache=True)
def choose_slot(b, i, site, n_slots, uf, ui, geo, n_uav):
    """The holding slot UAV i takes at `site` for a flight there: the one it holds already if it
    is at or bound for that site, else the free usable slot nearest to it (ties: lower slot), else
    -1 (every slot taken: the site point, shared; the separation count shows it)."""
    if n_slots <= 0:
        return -1
    if ui[b, i, SLOT_SITE] == site and ui[b, i, SLOT] >= 0:
        return ui[b, i, SLOT]
    x = uf[b, i, UX]
    y = uf[b, i, UY]
    best = -1
    best_d = math.inf
    for q in range(n_slots):
        if not geo.slot_ok[b, site, q]:
            continue
        taken = False
        for j in range(n_uav):
            if j != i and ui[b, j, SLOT_SITE] == site and ui[b, j, SLOT] == q:
                taken = True
                break
        if taken:
            continue
        at = geo.slot_site[b, site, q]
        d = math.hypot(geo.sites[b, at, 0] - x, geo.sites[b, at, 1] - y)
        if d < best_d:
            best_d = d
            best = q
    return best


@njit(cache=True)
def _claims(b, k, skip, ui, n_uav):
    """UAVs other than `skip` whose macro-action holds hotspot k."""
    c = 0
    for j in range(n_uav):
        if j != skip and ui[b, j, TASK] == GOTO_HOTSPOT and ui[b, j, TARGET] == k:
            c += 1
    return c


@njit(cache=True)
def hotspot_limit(b, k, prm, hf):
    """How many UAVs may hold hotspot k at once (paper §2.4: "normally at most one ... may be
    relaxed according to the fire intensity"): the fixed `max_uavs_per_hotspot`, or by intensity
    the drops it still needs, ceil((I - I_safe) / (eta * C_max)), at least one."""
    if prm[P_PER_HOT_BY_I] == 0.0:
        return prm[P_MAX_PER_HOT]
    need = math.ceil((hf[b, k, INTENSITY] - prm[P_I_SAFE]) / (prm[P_ETA] * prm[P_WATER_CAP]))
    return max(1.0, float(need))


@njit(cache=True)
def interruptible(b, i, prm, ui, hf):
    """May UAV i's current macro-action be replaced? Yes when none is running. A running one runs
    to completion (the sortie fuel rule guarantees it can), unless it can no longer achieve
    anything: a flight to a hotspot that has gone out."""
    if ui[b, i, TASK] < 0 or ui[b, i, DONE] != 0:
        return True
    return ui[b, i, TASK] == GOTO_HOTSPOT and hf[b, ui[b, i, TARGET], INTENSITY] <= prm[P_I_SAFE]


@njit(cache=True)
def check_command(b, i, kind, target, prm, uf, ui, hf, hi, sf, ei, geo, tmp, n_uav, n_src, n_hot):
    """Would UAV i accept command (kind, target) now? Reads the state, changes nothing.

    Returns (reason, changes, target, n_waypoints): reason is ACCEPTED or a refusal; `changes` is
    False when an accepted command leaves the UAV as it is (CONTINUE, or the running macro-action
    again); the flight's waypoints, if any, are in `tmp`. The agents' action masks call this same
    function on the state their messages describe, so masks and refusals cannot disagree."""
    if kind == CONTINUE:
        return ACCEPTED, False, target, 0
    if kind < 0 or kind > RETURN:
        return R_UNKNOWN, False, target, 0
    if ui[b, i, FAILED] != 0:
        return (R_REPAIRING if ui[b, i, AT_BASE] != 0 else R_FAILED), False, target, 0
    running = ui[b, i, TASK] >= 0 and ui[b, i, DONE] == 0
    if running:
        if kind == ui[b, i, TASK] and (kind == SCOOP or kind == DROP or kind == RETURN
                                       or target == ui[b, i, TARGET]):
            return ACCEPTED, False, target, 0  # choosing the running macro-action continues it
        if not interruptible(b, i, prm, ui, hf):
            return R_BUSY, False, target, 0
    home = ui[b, i, HOME]
    n_bases = ei[b, N_BASES]
    site_dist = geo.site_dist
    usable = uf[b, i, FUEL] - prm[P_RESERVE] + FUEL_TOL  # fuel a sortie may still spend
    n = 0
    if kind == GOTO_WATER:
        if target < 0 or target >= n_src:
            return R_BAD_TARGET, False, target, 0
        if sf[b, target, 2] < prm[P_Q_THRESH]:
            return R_SOURCE_UNUSABLE, False, target, 0
        length, n = plan(b, i, n_bases + target, uf, ui, ei, geo, tmp)
        if not math.isfinite(length):
            return R_NO_PATH, False, target, 0
        # the slot is at most the ring radius from the source: there and, later, home again
        ring = 2.0 * prm[P_SRC_RING_KM]
        if prm[P_FUEL_PER_KM] * (length + ring + site_dist[b, n_bases + target, home]) > usable:
            return R_FUEL, False, target, 0
    elif kind == SCOOP:
        target = ui[b, i, AT_SOURCE]
        if target < 0:
            return R_NOT_AT_SOURCE, False, target, 0
        if sf[b, target, 2] < prm[P_Q_THRESH]:
            return R_SOURCE_UNUSABLE, False, target, 0
        if uf[b, i, WATER] >= prm[P_WATER_CAP]:
            return R_TANK_FULL, False, target, 0
    elif kind == GOTO_HOTSPOT:
        if target < 0 or target >= n_hot or hi[b, target, PRESENT] == 0:
            return R_BAD_TARGET, False, target, 0
        if hf[b, target, INTENSITY] <= prm[P_I_SAFE]:
            return R_HOTSPOT_INACTIVE, False, target, 0
        if uf[b, i, WATER] <= 0.0:
            return R_NO_WATER, False, target, 0
        if _claims(b, target, i, ui, n_uav) >= hotspot_limit(b, target, prm, hf):
            return R_HOTSPOT_TAKEN, False, target, 0
        length, n = plan(b, i, n_bases + n_src + target, uf, ui, ei, geo, tmp)
        if not math.isfinite(length):
            return R_NO_PATH, False, target, 0
        ring = 2.0 * prm[P_HOT_RING_KM]
        if prm[P_FUEL_PER_KM] * (length + ring + site_dist[b, n_bases + n_src + target, home]) > usable:
            return R_FUEL, False, target, 0
    elif kind == DROP:
        target = ui[b, i, AT_HOT]
        if target < 0:
            return R_NOT_AT_HOTSPOT, False, target, 0
        if uf[b, i, WATER] <= 0.0:
            return R_NO_WATER, False, target, 0
    else:  # RETURN: always allowed; the sortie fuel rule keeps the way home affordable
        target = home
        if ui[b, i, AT_BASE] == 0:
            length, n = plan(b, i, home, uf, ui, ei, geo, tmp)
    return ACCEPTED, True, target, n


@njit(cache=True)
def _command(b, i, kind, target, prm, uf, ui, hf, hi, sf, ei, geo, wp, tmp, n_uav, n_src, n_hot):
    """Validate and apply one command. Returns ACCEPTED or a refusal reason."""
    reason, changes, target, n = check_command(b, i, kind, target, prm, uf, ui, hf, hi, sf, ei, geo,
                                               tmp, n_uav, n_src, n_hot)
    if not changes:
        return reason
    flight = kind == GOTO_WATER or kind == GOTO_HOTSPOT
    if flight and ui[b, i, AT_BASE] != 0 and not (ui[b, i, TASK] >= 0 and ui[b, i, DONE] == 0):
        ui[b, i, READY_STEP] = ei[b, T]  # joins its base's take-off queue (a waiting UAV keeps its place)
    if flight:
        # the holding slot at the destination; a ring slot is flown to instead of the site point
        site = ei[b, N_BASES] + target + (n_src if kind == GOTO_HOTSPOT else 0)
        n_slots = int(prm[P_SRC_SLOTS] if kind == GOTO_WATER else prm[P_HOT_SLOTS])
        slot = choose_slot(b, i, site, n_slots, uf, ui, geo, n_uav)
        if slot >= 0 and geo.slot_site[b, site, slot] != site:
            length, n = plan(b, i, geo.slot_site[b, site, slot], uf, ui, ei, geo, tmp)
        ui[b, i, SLOT_SITE] = site
        ui[b, i, SLOT] = slot
    elif kind == RETURN:
        ui[b, i, SLOT_SITE] = -1
        ui[b, i, SLOT] = -1
    ui[b, i, TASK] = kind
    ui[b, i, TARGET] = target
    if kind == RETURN and ui[b, i, AT_BASE] != 0:  # "return to base" while at base is standby
        ui[b, i, DONE] = 1
        return ACCEPTED
    ui[b, i, DONE] = 0
    if kind == GOTO_WATER or kind == GOTO_HOTSPOT or kind == RETURN:
        for w in range(n):
            wp[b, i, w, 0] = tmp[w, 0]
            wp[b, i, w, 1] = tmp[w, 1]
        ui[b, i, WP_N] = n
        ui[b, i, WP_I] = 0
    return ACCEPTED


@njit(cache=True)
def _near_nofly(b, ax, ay, bx, by, poly_box, n_poly, margin):
    """Segment a-b's bounding box meets some no-fly polygon's box grown by `margin`."""
    x0, x1 = min(ax, bx) - margin, max(ax, bx) + margin
    y0, y1 = min(ay, by) - margin, max(ay, by) + margin
    for p in range(n_poly):
        if x1 >= poly_box[b, p, 0] and x0 <= poly_box[b, p, 1] and \
                y1 >= poly_box[b, p, 2] and y0 <= poly_box[b, p, 3]:
            return True
    return False


@njit(cache=True)
def _fly(b, i, prm, uf, ui, ei, wp, raster, poly_box, so, track, track_n):
    """Advance along the waypoints by one step's distance. Returns (km flown, arrived). Each
    straight piece flown is appended to the UAV's track of this step as (time s, x, y) at its end,
    at cruise speed from the start of the step (the separation counter reads it)."""
    budget = prm[P_STEP_KM]
    s_per_km = prm[P_DT] / prm[P_STEP_KM]
    flown = 0.0
    cell = prm[P_CELL_KM]
    while ui[b, i, WP_I] < ui[b, i, WP_N]:
        w = ui[b, i, WP_I]
        x = uf[b, i, UX]
        y = uf[b, i, UY]
        dx = wp[b, i, w, 0] - x
        dy = wp[b, i, w, 1] - y
        d = math.hypot(dx, dy)
        if d <= budget + ARRIVE_TOL_KM:  # a waypoint within reach (or a rounding error) is reached
            nx, ny = wp[b, i, w, 0], wp[b, i, w, 1]
            ui[b, i, WP_I] += 1
            step = min(d, budget)
        else:
            if budget <= 0.0:
                break
            nx = x + dx * budget / d
            ny = y + dy * budget / d
            step = budget
        if step > 0.0:
            if _near_nofly(b, x, y, nx, ny, poly_box, ei[b, N_POLY], cell):
                entries, inside = geometry.count_nofly_entries(raster[b], cell, x, y, nx, ny,
                                                               ui[b, i, IN_NOFLY] != 0)
            else:  # far from every zone: skip the raster (it is large and cold in a batch)
                entries, inside = 0, False
            ui[b, i, IN_NOFLY] = 1 if inside else 0
            so[b, i, SO_NOFLY] += entries
            ui[b, i, AT_BASE] = 0
            ui[b, i, AT_SOURCE] = -1
            ui[b, i, AT_HOT] = -1
            k = track_n[b, i]
            track[b, i, k, 0] = (flown + step) * s_per_km
            track[b, i, k, 1] = nx
            track[b, i, k, 2] = ny
            track_n[b, i] = k + 1
        uf[b, i, UX] = nx
        uf[b, i, UY] = ny
        budget -= step
        flown += step
        if budget <= 0.0 and ui[b, i, WP_I] < ui[b, i, WP_N]:
            break
    return flown, ui[b, i, WP_I] >= ui[b, i, WP_N]


@njit(cache=True)
def _status(b, i, ui):
    if ui[b, i, FAILED] != 0:
        return ST_REPAIRING if ui[b, i, AT_BASE] != 0 else ST_FAILED
    task = ui[b, i, TASK]
    done = ui[b, i, DONE] != 0
    if ui[b, i, AT_BASE] != 0 and (done or task < 0):
        return ST_STANDBY
    if ui[b, i, AT_BASE] != 0 and (task == GOTO_WATER or task == GOTO_HOTSPOT):
        return ST_WAITING_TAKEOFF  # a flight accepted, its base's take-off slot not yet given
    if task == GOTO_WATER:
        return ST_HOLDING if done else ST_TO_WATER
    if task == SCOOP:
        return ST_HOLDING if done else ST_SCOOPING
    if task == GOTO_HOTSPOT:
        return ST_AT_HOTSPOT if done else ST_TO_HOTSPOT
    if task == RETURN:
        return ST_RETURNING
    return ST_HOLDING


@njit(cache=True)
def strike(b, i, repair_steps, uf, ui, ei, geo, wp, tmp):
    """UAV i fails now: it must return to its base (paper §2.4) and is repaired there for
    `repair_steps` steps after landing (on the ground: from now)."""
    ui[b, i, FAILED] = 1
    if ui[b, i, AT_BASE] != 0:  # fault found on the ground: repair starts now
        ui[b, i, TASK] = RETURN
        ui[b, i, TARGET] = ui[b, i, HOME]
        ui[b, i, DONE] = 1
        ui[b, i, REPAIR_LEFT] = repair_steps
    elif not (ui[b, i, TASK] == RETURN and ui[b, i, DONE] == 0):
        home = ui[b, i, HOME]
        length, n = plan(b, i, home, uf, ui, ei, geo, tmp)
        for w in range(n):
            wp[b, i, w, 0] = tmp[w, 0]
            wp[b, i, w, 1] = tmp[w, 1]
        ui[b, i, WP_N] = n
        ui[b, i, WP_I] = 0
        ui[b, i, TASK] = RETURN
        ui[b, i, TARGET] = home
        ui[b, i, DONE] = 0
    ui[b, i, SLOT_SITE] = -1  # going home: its holding slot is free again
    ui[b, i, SLOT] = -1


@njit(cache=True)
def _track_at(tr, k, n, t):
    """Position at time t on a track, t within piece k (from breakpoint k-1 to k); past the last
    breakpoint the UAV holds there."""
    if k >= n:
        return tr[n - 1, 1], tr[n - 1, 2]
    if t >= tr[k, 0]:
        return tr[k, 1], tr[k, 2]
    t0 = tr[k - 1, 0]
    f = (t - t0) / (tr[k, 0] - t0)
    return tr[k - 1, 1] + f * (tr[k, 1] - tr[k - 1, 1]), tr[k - 1, 2] + f * (tr[k, 2] - tr[k - 1, 2])


@njit(cache=True)
def pair_conflicts(tr_i, n_i, tr_j, n_j, t_end, sep2, was_in):
    """Two UAVs' motion over [0, t_end] of one step, each piecewise linear in time (its track):
    between consecutive breakpoints of either track both move in straight lines, so their relative
    position is linear and |r(s)|^2 < D^2 is a quadratic in s, solved exactly. Returns
    (encounters begun, exposure s, closest approach^2 within D (inf if none), within D at t_end,
    x, y where the first began). An encounter begins whenever the pair goes from D or more apart to
    closer than D; `was_in` says it was closer at the end of the last step (no new one at t = 0)."""
    xi, yi = tr_i[0, 1], tr_i[0, 2]
    xj, yj = tr_j[0, 1], tr_j[0, 2]
    rx, ry = xi - xj, yi - yj
    inside = rx * rx + ry * ry < sep2
    new = 0
    exposure = 0.0
    dmin2 = math.inf
    ex, ey = math.nan, math.nan
    if inside:
        dmin2 = rx * rx + ry * ry
        if not was_in:
            new = 1
            ex, ey = 0.5 * (xi + xj), 0.5 * (yi + yj)
    if n_i == 1 and n_j == 1:  # both held still all step
        return new, (t_end if inside else 0.0), dmin2, inside, ex, ey
    t0 = 0.0
    ki = 1
    kj = 1
    while t0 < t_end:
        ti = tr_i[ki, 0] if ki < n_i else math.inf
        tj = tr_j[kj, 0] if kj < n_j else math.inf
        t1 = min(ti, tj, t_end)
        xi1, yi1 = _track_at(tr_i, ki, n_i, t1)
        xj1, yj1 = _track_at(tr_j, kj, n_j, t1)
        sx, sy = xi1 - xj1, yi1 - yj1
        dx, dy = sx - rx, sy - ry
        a = dx * dx + dy * dy
        bq = 2.0 * (rx * dx + ry * dy)
        c = rx * rx + ry * ry - sep2
        if a <= 1e-18:  # no relative motion: within D throughout or not at all
            lo, hi, s_min = (0.0, 1.0, 0.0) if c < 0.0 else (1.0, 0.0, 0.0)
        else:
            s_min = min(1.0, max(0.0, -bq / (2.0 * a)))
            disc = bq * bq - 4.0 * a * c
            lo, hi = 1.0, 0.0
            if disc > 0.0:
                sq = math.sqrt(disc)
                lo = max(0.0, (-bq - sq) / (2.0 * a))
                hi = min(1.0, (-bq + sq) / (2.0 * a))
        if lo < hi:
            exposure += (t1 - t0) * (hi - lo)
            dmin2 = min(dmin2, max(0.0, a * s_min * s_min + bq * s_min + c + sep2))
            if not inside:  # came within D inside this piece: a crossing between the samples counts
                if new == 0:
                    ex = 0.5 * (xi + lo * (xi1 - xi) + xj + lo * (xj1 - xj))
                    ey = 0.5 * (yi + lo * (yi1 - yi) + yj + lo * (yj1 - yj))
                new += 1
        if ti <= t1:
            ki += 1
        if tj <= t1:
            kj += 1
        t0 = t1
        xi, yi, xj, yj = xi1, yi1, xj1, yj1
        rx, ry = sx, sy
        inside = rx * rx + ry * ry < sep2
    return new, exposure, dmin2, inside, ex, ey


@njit(cache=True)
def _count_separation(b, prm, ef, ei, so, sof, sep, n_uav, box, order, was_in):
    """Separation conflicts of this step between UAVs airborne at the same times (docs/simulator.md,
    'Separation'): encounters begun, exposure (pair-seconds within D_safe), closest approach.
    Only pairs whose tracks' bounding boxes come within D_safe can meet; they are found by sorting
    the boxes along x (sweep and prune). `box` (N, 4), `order` (N) and `was_in` (N, N) are scratch."""
    d_safe = prm[P_SEP]
    sep2 = d_safe * d_safe
    dt = prm[P_DT]
    n_air = 0
    for i in range(n_uav):
        if sep.air_to[b, i] < 0.0:  # not airborne in this step: in no conflict
            continue
        x0 = x1 = sep.track[b, i, 0, 1]
        y0 = y1 = sep.track[b, i, 0, 2]
        for k in range(1, sep.track_n[b, i]):
            x0 = min(x0, sep.track[b, i, k, 1])
            x1 = max(x1, sep.track[b, i, k, 1])
            y0 = min(y0, sep.track[b, i, k, 2])
            y1 = max(y1, sep.track[b, i, k, 2])
        box[i, 0], box[i, 1], box[i, 2], box[i, 3] = x0, x1, y0, y1
        a = n_air  # insertion sort of the airborne UAVs by the left edge of their box
        while a > 0 and box[order[a - 1], 0] > x0:
            order[a] = order[a - 1]
            a -= 1
        order[a] = i
        n_air += 1
    for i in range(n_uav):
        for j in range(i + 1, n_uav):
            was_in[i, j] = sep.pair_in[b, i, j]
            sep.pair_in[b, i, j] = 0  # an encounter goes on only for the pairs found within D_safe below
            sep.pair_new[b, i, j] = 0
            sep.pair_min[b, i, j] = math.inf
            sep.pair_exp[b, i, j] = 0.0
    for a in range(n_air):
        p = order[a]
        for c in range(a + 1, n_air):
            q = order[c]
            if box[q, 0] - box[p, 1] >= d_safe:  # this and every later box start too far right
                break
            gx = max(0.0, box[q, 0] - box[p, 1], box[p, 0] - box[q, 1])
            gy = max(0.0, box[q, 2] - box[p, 3], box[p, 2] - box[q, 3])
            if gx * gx + gy * gy >= sep2:
                continue
            i, j = min(p, q), max(p, q)
            t_end = min(sep.air_to[b, i], sep.air_to[b, j])
            new, exposure, dmin2, inside, ex, ey = pair_conflicts(
                sep.track[b, i], sep.track_n[b, i], sep.track[b, j], sep.track_n[b, j], t_end, sep2,
                was_in[i, j] != 0)
            # an encounter ends when the pair is D or more apart, or when one of them lands
            sep.pair_in[b, i, j] = 1 if (inside and t_end >= dt) else 0
            sep.pair_exp[b, i, j] = exposure
            if dmin2 < math.inf:
                d = math.sqrt(dmin2)
                sep.pair_min[b, i, j] = d
                ef[b, SEP_MIN_KM] = min(ef[b, SEP_MIN_KM], d)
            if new > 0:
                sep.pair_new[b, i, j] = new
                sep.pair_xy[b, i, j, 0] = ex
                sep.pair_xy[b, i, j, 1] = ey
                ei[b, SEP_CONFLICTS] += new
                so[b, i, SO_SEP] += new
                so[b, j, SO_SEP] += new
    for i in range(n_uav):  # summed in pair order, so the total does not depend on the sweep's order
        for j in range(i + 1, n_uav):
            if sep.pair_exp[b, i, j] != 0.0:
                ef[b, SEP_EXPOSURE_S] += sep.pair_exp[b, i, j]


@njit(cache=True)
def _takeoffs(b, prm, ui, n_uav, n_bases, launch):
    """Which UAVs waiting at their base take off this step: at most `takeoffs_per_base_per_step`
    per base (0: no limit), first come first served (the step the flight was accepted, then the
    lower index). A UAV one step behind another on the same path is one step's flight, 1.39 km,
    behind it: apart by more than D_safe."""
    limit = int(prm[P_TAKEOFFS])
    for i in range(n_uav):
        launch[i] = limit == 0
    if limit == 0:
        return
    for j in range(n_bases):
        for _ in range(limit):
            best = -1
            for i in range(n_uav):
                task = ui[b, i, TASK]
                if ui[b, i, HOME] != j or launch[i] or ui[b, i, AT_BASE] == 0 or ui[b, i, DONE] != 0:
                    continue
                if task != GOTO_WATER and task != GOTO_HOTSPOT:
                    continue
                if best < 0 or ui[b, i, READY_STEP] < ui[b, best, READY_STEP]:
                    best = i
            if best < 0:
                break
            launch[best] = True


@njit(cache=True)
def step_kernel(commands, prm, uf, ui, hf, hi, sf, ef, ei, refusals, so, sof, geo, wp, raster,
                poly_box, ring_inc, ring_agg, sep, n_uav, n_src, n_hot):
    n_env = uf.shape[0]
    tmp = np.zeros((wp.shape[2], 2))
    launch = np.zeros(n_uav, np.bool_)
    box = np.zeros((n_uav, 4))
    order = np.zeros(n_uav, np.int64)
    was_in = np.zeros((n_uav, n_uav), np.int64)
    for b in range(n_env):
        if ei[b, ENV_DONE] != 0:
            continue
        seed = ei[b, SEED]
        t = ei[b, T]
        for c in range(N_CAUSES):
            ei[b, EV_STEP + c] = 0
        so[b, :, :] = 0
        so[b, :, SO_DROP_HOT] = -1
        sof[b, :, :] = 0.0

        # 1. commands
        for i in range(n_uav):
            if commands[b, i, 0] == CONTINUE:  # the common case; skip the call's overhead
                so[b, i, SO_REFUSED] = ACCEPTED
                continue
            reason = _command(b, i, commands[b, i, 0], commands[b, i, 1], prm, uf, ui, hf, hi, sf,
                              ei, geo, wp, tmp, n_uav, n_src, n_hot)
            so[b, i, SO_REFUSED] = reason
            if reason != ACCEPTED:
                refusals[b, reason] += 1

        # 2. one step of each macro-action (a flight from a base waits for its take-off slot)
        _takeoffs(b, prm, ui, n_uav, ei[b, N_BASES], launch)
        for i in range(n_uav):
            sep.track[b, i, 0, 0] = 0.0
            sep.track[b, i, 0, 1] = uf[b, i, UX]
            sep.track[b, i, 0, 2] = uf[b, i, UY]
            sep.track_n[b, i] = 1
            sep.air_to[b, i] = prm[P_DT] if ui[b, i, AT_BASE] == 0 else -1.0
        for i in range(n_uav):
            task = ui[b, i, TASK]
            if task < 0 or ui[b, i, DONE] != 0:
                continue
            if task == GOTO_WATER or task == GOTO_HOTSPOT or task == RETURN:
                if ui[b, i, AT_BASE] != 0 and task != RETURN and not launch[i]:
                    continue  # waiting on the ground for its base's next take-off slot
                flown, arrived = _fly(b, i, prm, uf, ui, ei, wp, raster, poly_box, so, sep.track, sep.track_n)
                if ui[b, i, AT_BASE] == 0:
                    sep.air_to[b, i] = prm[P_DT]  # airborne from the start of the step (took off at t = 0)
                burn = flown * prm[P_FUEL_PER_KM]
                uf[b, i, FUEL] = max(0.0, uf[b, i, FUEL] - burn)
                uf[b, i, UAV_FUEL_USED] += burn
                ef[b, FUEL_TOTAL] += burn
                sof[b, i, SOF_FUEL] = burn
                sof[b, i, SOF_DIST] = flown
                if arrived:
                    ui[b, i, DONE] = 1
                    if task == GOTO_WATER:
                        ui[b, i, AT_SOURCE] = ui[b, i, TARGET]
                    elif task == GOTO_HOTSPOT:
                        ui[b, i, AT_HOT] = ui[b, i, TARGET]
                    else:  # landed: refuel is an instant reset (paper §2.4)
                        sep.air_to[b, i] = sep.track[b, i, sep.track_n[b, i] - 1, 0]
                        ui[b, i, AT_BASE] = 1
                        ei[b, LANDINGS] += 1
                        ef[b, LANDING_FUEL_MIN] = min(ef[b, LANDING_FUEL_MIN], uf[b, i, FUEL])
                        so[b, i, SO_LANDED] = 1
                        uf[b, i, FUEL] = prm[P_FUEL_CAP]
                        if ui[b, i, FAILED] != 0:
                            ui[b, i, REPAIR_LEFT] = int(prm[P_REPAIR_STEPS])
            elif task == SCOOP:
                uf[b, i, WATER] = min(prm[P_WATER_CAP], uf[b, i, WATER] + prm[P_SCOOP] * prm[P_DT])
                if uf[b, i, WATER] >= prm[P_WATER_CAP]:
                    ui[b, i, DONE] = 1
                    so[b, i, SO_SCOOPED] = 1
            elif task == DROP:
                k = ui[b, i, TARGET]
                load = uf[b, i, WATER]
                before = hf[b, k, INTENSITY]
                if before > prm[P_I_SAFE]:
                    ei[b, EFFECTIVE] += 1
                hf[b, k, INTENSITY] = max(0.0, before - prm[P_ETA] * load)
                if hi[b, k, FIRST_DROP] < 0:
                    hi[b, k, FIRST_DROP] = t + 1
                uf[b, i, WATER] = 0.0
                ef[b, WATER_DROPPED] += load
                ei[b, DROPS] += 1
                ui[b, i, UAV_DROPS] += 1
                ui[b, i, DONE] = 1
                so[b, i, SO_DROP_HOT] = k

        # 3. fire spread on active hotspots, after the drops (paper §2.4)
        inc = 0.0
        if prm[P_SPREAD_ON] != 0.0:
            p = spread_probability(ef[b, WIND], prm[P_SLOPE], prm[P_P_BASE], prm[P_P_WIND],
                                   prm[P_P_SLOPE], prm[P_P_MAX])
            for k in range(n_hot):
                if hi[b, k, PRESENT] == 0 or hf[b, k, INTENSITY] <= prm[P_I_SAFE]:
                    continue
                if rng.uniform(seed, rng.STREAM_SPREAD, t, k) < p:
                    grown = hf[b, k, INTENSITY] * prm[P_GROWTH]
                    inc += grown - hf[b, k, INTENSITY]
                    hf[b, k, INTENSITY] = grown
                    hf[b, k, BURNED] += prm[P_BURN]

        # 4. the clock advances: arrivals, failures, wind
        t += 1
        ei[b, T] = t
        for k in range(n_hot):
            if hi[b, k, PRESENT] == 0 and hi[b, k, APPEAR_STEP] == t:
                if prm[P_SLOT_CAP] > 0:  # "an unused fixed-capacity hotspot slot is activated" (paper §5.5)
                    active = 0
                    for q in range(n_hot):
                        if hi[b, q, PRESENT] != 0 and hf[b, q, INTENSITY] > prm[P_I_SAFE]:
                            active += 1
                    if active >= prm[P_SLOT_CAP]:
                        hi[b, k, APPEAR_STEP] = -1  # no unused slot: this arrival never appears
                        ei[b, ARRIVALS_SKIPPED] += 1
                        continue
                hi[b, k, PRESENT] = 1
                ei[b, ARRIVALS] += 1
                ef[b, DENOM_I] += hf[b, k, INTENSITY]
                if hf[b, k, INTENSITY] > prm[P_NEW_HOT_I]:
                    ei[b, EV_STEP + EV_NEW] = 1
        if prm[P_FAIL_P] > 0.0:
            for i in range(n_uav):
                if rng.uniform(seed, rng.STREAM_FAILURE, t, i) < prm[P_FAIL_P]:
                    ei[b, FAILURES] += 1
                    ei[b, EV_STEP + EV_FAIL] = 1
                    so[b, i, SO_FAILED] = 1
                    strike(b, i, int(prm[P_REPAIR_STEPS]), uf, ui, ei, geo, wp, tmp)
        ef[b, WIND], ef[b, WIND_DIR] = _wind(seed, t, prm)

        # repairs tick on the ground
        for i in range(n_uav):
            if ui[b, i, FAILED] != 0 and ui[b, i, AT_BASE] != 0 and ui[b, i, TASK] == RETURN \
                    and ui[b, i, DONE] != 0:
                if ui[b, i, REPAIR_LEFT] <= 0:  # repair_steps full steps on the ground: fixed
                    ui[b, i, FAILED] = 0
                else:
                    ui[b, i, REPAIR_LEFT] -= 1

        # 5. events, accumulators, termination
        for i in range(n_uav):
            ratio = uf[b, i, FUEL] / prm[P_FUEL_CAP]
            if ratio >= prm[P_LOW_FUEL]:
                ui[b, i, FUEL_ARMED] = 1
            elif ui[b, i, FUEL_ARMED] != 0:
                ui[b, i, FUEL_ARMED] = 0
                so[b, i, SO_LOW_FUEL] = 1
                if ui[b, i, FAILED] == 0:
                    ei[b, EV_STEP + EV_FUEL] = 1
        agg = 0.0
        n_active = 0
        for k in range(n_hot):
            if hi[b, k, PRESENT] != 0:
                agg += hf[b, k, INTENSITY]
                if hf[b, k, INTENSITY] > prm[P_I_SAFE]:
                    n_active += 1
        window = int(prm[P_RATE_WINDOW])
        slot = t % (window + 1)
        ring_inc[b, slot] = inc
        ring_agg[b, slot] = agg
        if t >= window:
            grown = 0.0
            for s in range(window + 1):
                if s != (t - window) % (window + 1):
                    grown += ring_inc[b, s]
            then = ring_agg[b, (t - window) % (window + 1)]
            fast = then > 0.0 and grown > prm[P_RATE] * then
            if fast and ei[b, RATE_ARMED] != 0:
                ei[b, EV_STEP + EV_RATE] = 1
            ei[b, RATE_ARMED] = 0 if fast else 1
        ef[b, AGG_I] = agg
        ef[b, SUM_I] += agg
        ei[b, N_ACTIVE] = n_active
        fired = 0
        for c in range(N_CAUSES):
            if ei[b, EV_STEP + c] != 0:
                ei[b, EV_TOTAL + c] += 1
                fired = 1
        ei[b, EVENT_NOW] = fired
        ei[b, EVENT_STEPS] += fired

        for i in range(n_uav):
            ui[b, i, STATUS] = _status(b, i, ui)
            if n_active > 0 and ui[b, i, FAILED] == 0:
                ei[b, OP_STEPS] += 1
                if ui[b, i, STATUS] == ST_STANDBY:
                    ei[b, IDLE_STEPS] += 1
        _count_separation(b, prm, ef, ei, so, sof, sep, n_uav, box, order, was_in)
        for i in range(n_uav):
            ei[b, NOFLY_ENTRIES] += so[b, i, SO_NOFLY]

        if n_active == 0:
            ei[b, ENV_DONE] = 1
        elif t >= prm[P_STEP_LIMIT]:
            ei[b, ENV_DONE] = 1
            ei[b, TIMED_OUT] = 1


class FireFightSim:
    """A batch of FireFightSim environments over one scenario.

    `reset(seeds)` draws each environment's layout from its seed; `step(commands)` advances every
    environment that is not done by one 10 s step. `commands` is int (B, N, 2): macro-action kind
    (CONTINUE, GOTO_WATER, SCOOP, GOTO_HOTSPOT, DROP, RETURN) and its target index. Finished
    environments stay frozen until reset (pass `env_ids` to reset some of them).
    """

    def __init__(self, scenario: Scenario, batch_size: int = 1, flight_mode: str = "planned"):
        if flight_mode not in ("planned", "direct"):
            raise ValueError(f"flight_mode must be 'planned' or 'direct', got {flight_mode!r}")
        sc = scenario
        self.scenario = sc
        self.flight_mode = flight_mode
        self.params = pack_params(sc)
        B = self.batch_size = int(batch_size)
        N = self.n_uav = sc.n_uavs
        M = self.n_bases = sc.n_bases
        S = self.n_sources = sc.water.count
        H = self.n_hotspots = sc.n_hotspots_total
        self.n_scheduled = sc.n_hotspots_scheduled  # the layout's; the rest are kept for injected fires
        P = max(1, sc.nofly.zones + sc.nofly.ravines)
        NN = P * ZONE_VERTICES
        G = int(round(sc.map.side_km * 1000 / sc.map.cell_m))
        self.home = sc.uav_homes
        self.uf = np.zeros((B, N, UF_LEN))
        self.ui = np.zeros((B, N, UI_LEN), np.int64)
        self.hf = np.zeros((B, H, 5))
        self.hi = np.zeros((B, H, 4), np.int64)
        self.sf = np.zeros((B, S, 3))
        self.ef = np.zeros((B, EF_LEN))
        self.ei = np.zeros((B, EI_LEN), np.int64)
        self.refusals = np.zeros((B, N_REASONS), np.int64)
        self.so = np.zeros((B, N, 8), np.int64)
        self.sof = np.zeros((B, N, 2))
        n_src_slots, n_hot_slots = source_slots(sc), hotspot_slots(sc)
        slot_site = slot_sites(M, S, H, n_src_slots, n_hot_slots)
        NF = M + S + H  # fixed sites: bases, sources, hotspots; then the holding slots off their points
        NS = max(NF, int(slot_site.max()) + 1)
        self.polys = np.zeros((B, P, ZONE_VERTICES, 2))
        self.infl = np.zeros((B, P, ZONE_VERTICES, 2))
        self.poly_n = np.zeros((B, P), np.int64)
        self.nodes = np.zeros((B, NN, 2))
        self.node_ok = np.zeros((B, NN), np.bool_)
        self.gdist = np.zeros((B, NN, NN))
        self.gnxt = np.zeros((B, NN, NN), np.int64)
        self.sites = np.zeros((B, NS, 2))
        self.site_see = np.zeros((B, NS, NN))
        self.site_node = np.zeros((B, NS, NN))
        self.site_first = np.zeros((B, NS, NN), np.int64)
        self.site_dist = np.zeros((B, NS, NS))
        self.site_clear = np.zeros((B, NS, NS), np.bool_)
        spacing = sc.safety.slot_spacing_km
        self.slot_off = np.zeros(slot_site.shape + (2,))  # offset of each slot from its site point
        self.slot_off[M:M + S, :n_src_slots] = slot_offsets(n_src_slots, spacing, False)[0][:n_src_slots]
        self.slot_off[M + S:, :n_hot_slots] = slot_offsets(n_hot_slots, spacing, True)[0][:n_hot_slots]
        self.slot_site = np.repeat(slot_site[None], B, axis=0)
        self.slot_ok = np.zeros(self.slot_site.shape, np.bool_)
        self.geo = Geo(self.infl, self.poly_n, self.nodes, self.node_ok, self.gdist, self.gnxt,
                       self.sites, self.site_see, self.site_node, self.site_first, self.site_dist,
                       self.site_clear, self.slot_site, self.slot_ok)
        self.wp = np.zeros((B, N, NN + 2, 2))
        # a step's breakpoints: the start, each waypoint reached (at most NN + 2) and where it stops
        self.sep = Separation(np.zeros((B, N, NN + 3, 3)), np.zeros((B, N), np.int64), np.full((B, N), -1.0),
                              np.zeros((B, N, N), np.int64), np.zeros((B, N, N), np.int64),
                              np.zeros((B, N, N, 2)), np.full((B, N, N), np.inf), np.zeros((B, N, N)))
        self.raster = np.zeros((B, G, G), np.uint8)
        self.poly_box = np.zeros((B, P, 4))  # x0, x1, y0, y1 of each polygon
        window = int(self.params[P_RATE_WINDOW])
        self.ring_inc = np.zeros((B, window + 1))
        self.ring_agg = np.zeros((B, window + 1))
        self.layouts: list[Layout | None] = [None] * B
        self.injected = np.zeros(B, np.int64)         # identities taken by injected fires (schedule_hotspot)
        self.repair_due = np.full((B, N), -1, np.int64)  # an injected failure's own repair steps, until it lands
        self.ei[:, ENV_DONE] = 1

    # ------------------------------------------------------------------ reset / step
    def reset(self, seeds: Sequence[int], env_ids: Sequence[int] | None = None) -> None:
        env_ids = list(range(self.batch_size)) if env_ids is None else list(env_ids)
        if len(seeds) != len(env_ids):
            raise ValueError(f"reset: {len(seeds)} seeds for {len(env_ids)} environments")
        for seed, b in zip(seeds, env_ids):
            self._reset_one(b, int(seed))

    def _reset_one(self, b: int, seed: int) -> None:
        self.load_layout(b, seed, sample_layout(self.scenario, seed))

    def load_layout(self, b: int, seed: int, lay: Layout) -> None:
        """Reset environment b onto a given layout (tests and users build layouts by hand)."""
        sc, prm = self.scenario, self.params
        if (len(lay.bases), len(lay.sources), len(lay.hotspots)) != (self.n_bases, self.n_sources, self.n_scheduled):
            raise ValueError(f"layout has {len(lay.bases)} bases, {len(lay.sources)} sources, "
                             f"{len(lay.hotspots)} hotspots; scenario {sc.name!r} needs "
                             f"{self.n_bases}, {self.n_sources}, {self.n_scheduled}")
        H = self.n_scheduled
        air = lay.airspace
        self.layouts[b] = lay
        self.ei[b] = 0
        self.ef[b] = 0.0
        self.refusals[b] = 0
        self.ei[b, SEED] = seed
        self.ei[b, RATE_ARMED] = 1
        self.load_airspace(b, air, self.flight_mode == "planned")
        layout_sites = self.n_bases + self.n_sources + H
        self.sites[b] = 0.0
        self.sites[b, :layout_sites] = np.concatenate([lay.bases, lay.sources, lay.hotspots])
        self.sf[b, :, :2] = lay.sources
        self.sf[b, :, 2] = lay.quality
        fixed = np.zeros(self.n_fixed_sites, np.bool_)
        fixed[:layout_sites] = True  # an injected fire's site and slots are added when it is scheduled
        known = self.place_slots(b, fixed)
        known[:layout_sites] = True
        self.site_dist[b] = np.inf
        self.site_clear[b] = False
        self.fill_site_tables(b, known, known)
        self.slot_ok[b] = False
        self._check_slots(b, fixed)
        self.hf[b] = 0.0
        self.hi[b] = 0
        self.hf[b, :H, HX], self.hf[b, :H, HY] = lay.hotspots[:, 0], lay.hotspots[:, 1]
        self.hf[b, :H, INTENSITY] = lay.intensity
        self.hf[b, :H, I_APPEAR] = lay.intensity
        self.hi[b, :H, PRIORITY] = lay.priority
        self.hi[b, :H, APPEAR_STEP] = lay.appear_step
        self.hi[b, H:, APPEAR_STEP] = -1  # kept for injected fires: never appear unless scheduled
        self.hi[b, :, FIRST_DROP] = -1
        self.hi[b, :H, PRESENT] = lay.appear_step == 0
        self.injected[b] = 0
        self.repair_due[b] = -1
        self.uf[b] = 0.0
        self.ui[b] = 0
        self.uf[b, :, UX] = lay.bases[self.home, 0]
        self.uf[b, :, UY] = lay.bases[self.home, 1]
        self.uf[b, :, FUEL] = prm[P_FUEL_CAP]
        self.ui[b, :, HOME] = self.home
        self.ui[b, :, TASK] = CONTINUE
        self.ui[b, :, AT_BASE] = 1
        self.ui[b, :, AT_SOURCE] = -1
        self.ui[b, :, AT_HOT] = -1
        self.ui[b, :, FUEL_ARMED] = 1
        self.ui[b, :, STATUS] = ST_STANDBY
        self.ui[b, :, SLOT_SITE] = -1
        self.ui[b, :, SLOT] = -1
        initial = float(lay.intensity[lay.appear_step == 0].sum())
        self.ef[b, INIT_I] = initial
        self.ef[b, DENOM_I] = initial
        self.ef[b, SUM_I] = initial  # the t = 0 term of J_fire
        self.ef[b, AGG_I] = initial
        self.ef[b, LANDING_FUEL_MIN] = np.inf
        self.ef[b, SEP_MIN_KM] = np.inf
        self.ef[b, WIND], self.ef[b, WIND_DIR] = _wind(seed, 0, prm)
        self.ring_inc[b] = 0.0
        self.ring_agg[b] = 0.0
        self.wp[b] = 0.0
        self.ring_agg[b, 0] = initial
        self.ei[b, N_ACTIVE] = int((lay.appear_step == 0).sum())
        self.so[b] = 0
        self.so[b, :, SO_DROP_HOT] = -1
        self.sof[b] = 0.0
        self.sep.track[b] = 0.0
        self.sep.track_n[b] = 0
        self.sep.air_to[b] = -1.0
        self.sep.pair_in[b] = 0
        self.sep.pair_new[b] = 0
        self.sep.pair_xy[b] = 0.0
        self.sep.pair_min[b] = np.inf
        self.sep.pair_exp[b] = 0.0

    @property
    def n_fixed_sites(self) -> int:
        return self.n_bases + self.n_sources + self.n_hotspots

    def place_slots(self, b: int, fixed: np.ndarray) -> np.ndarray:
        """Put the holding slots of the given fixed sites (a mask over the NF fixed sites) at their
        positions in the site array; returns the mask over all sites of the slot sites placed."""
        placed = np.zeros(self.sites.shape[1], np.bool_)
        for s in np.flatnonzero(fixed):
            for q in np.flatnonzero(self.slot_site[b, s] >= 0):
                at = self.slot_site[b, s, q]
                self.sites[b, at] = self.sites[b, s] + self.slot_off[s, q]
                placed[at] = True
        return placed

    def _check_slots(self, b: int, fixed: np.ndarray) -> None:
        """Which holding slots of the given fixed sites are usable: those whose straight line from
        their site is clear, so the fuel rule's bound (the ring radius there and back) holds."""
        for s in np.flatnonzero(fixed):
            idx = np.maximum(self.slot_site[b, s], 0)
            self.slot_ok[b, s] = (self.slot_site[b, s] >= 0) & self.site_clear[b, s, idx]

    def load_airspace(self, b: int, air, planned: bool) -> None:
        """Environment b's no-fly polygons, visibility graph and raster (agents' views use it too)."""
        self.ei[b, PLANNED] = int(planned)
        self.ei[b, N_POLY] = air.n_poly
        self.ei[b, N_NODES] = air.n_nodes
        self.ei[b, N_BASES] = self.n_bases
        self.ei[b, N_SOURCES] = self.n_sources
        self.polys[b], self.infl[b], self.poly_n[b] = air.polys, air.inflated, air.poly_n
        self.nodes[b], self.node_ok[b] = air.nodes, air.node_ok
        self.gdist[b], self.gnxt[b] = air.dist, air.nxt
        geometry.rasterize(air.polys, air.poly_n, air.n_poly, self.params[P_CELL_KM], self.raster[b])
        self.poly_box[b] = 0.0
        for p in range(air.n_poly):
            poly = air.polys[p, : air.poly_n[p]]
            self.poly_box[b, p] = poly[:, 0].min(), poly[:, 0].max(), poly[:, 1].min(), poly[:, 1].max()

    def fill_site_tables(self, b: int, known: np.ndarray, fresh: np.ndarray) -> None:
        """Path tables between the `known` sites, for pairs involving a `fresh` one."""
        if self.ei[b, PLANNED]:
            geometry.build_site_tables(self.sites[b], known, fresh, self.infl[b], self.poly_n[b],
                                       self.ei[b, N_POLY], self.nodes[b], self.node_ok[b],
                                       self.ei[b, N_NODES], self.gdist[b], self.site_see[b],
                                       self.site_node[b], self.site_first[b], self.site_dist[b],
                                       self.site_clear[b])
        else:
            sites = self.sites[b]
            pair = np.outer(known, known) & (fresh[:, None] | fresh[None, :])
            euclid = np.linalg.norm(sites[:, None] - sites[None], axis=2)
            self.site_dist[b][pair] = euclid[pair]
            self.site_clear[b][pair] = True

    def step(self, commands: np.ndarray) -> None:
        commands = np.ascontiguousarray(commands, dtype=np.int64)
        if commands.shape != (self.batch_size, self.n_uav, 2):
            raise ValueError(f"commands must have shape {(self.batch_size, self.n_uav, 2)}, got {commands.shape}")
        step_kernel(commands, self.params, self.uf, self.ui, self.hf, self.hi, self.sf, self.ef,
                    self.ei, self.refusals, self.so, self.sof, self.geo, self.wp, self.raster,
                    self.poly_box, self.ring_inc, self.ring_agg, self.sep, self.n_uav, self.n_sources,
                    self.n_hotspots)
        if (self.repair_due >= 0).any():
            self._own_repairs()

    # ------------------------------------------------------------------ injected events (sim_node/injections.py)
    def schedule_hotspot(self, b: int, x: float, y: float, intensity: float, priority: int, step: int) -> int:
        """Schedule a fire of the user's to appear at `step` (> t) exactly as a scheduled arrival
        does: the step's kernel makes it present, counts it, and fires `new_hotspot` above the
        event threshold. Takes the next identity kept for injected fires; returns it. Raises
        ValueError naming what does not fit (no identity left, a past step, inside a no-fly zone,
        off the map, out of reach)."""
        t = int(self.ei[b, T])
        if step <= t:
            raise ValueError(f"at_step {step} is not after the current step {t}")
        k = self.n_scheduled + int(self.injected[b])
        if k >= self.n_hotspots:
            raise ValueError(f"no hotspot identity left for injected fires (hotspots.injected_capacity = "
                             f"{self.n_hotspots - self.n_scheduled})")
        side = self.scenario.map.side_km
        if not (0.0 <= x <= side and 0.0 <= y <= side):
            raise ValueError(f"({x}, {y}) km is off the {side:g} km map")
        for p in range(int(self.ei[b, N_POLY])):
            if geometry.point_in_polygon(x, y, self.polys[b, p], self.poly_n[b, p]):
                raise ValueError(f"({x}, {y}) km is inside no-fly polygon {p}")
        site = self.site_index("hotspot", k)
        self.sites[b, site] = (x, y)
        fixed = np.zeros(self.n_fixed_sites, np.bool_)
        fixed[:site + 1] = True  # the layout's sites, earlier injected fires and this one
        new = np.zeros_like(fixed)
        new[site] = True
        fresh = self.place_slots(b, new)  # its holding slots
        fresh[site] = True
        known = self.place_slots(b, fixed)
        known[:site + 1] = True
        self.fill_site_tables(b, known, fresh)
        if not np.isfinite(self.site_dist[b, site, :self.n_bases + self.n_sources]).all():
            self.site_dist[b, fresh, :] = np.inf
            self.site_dist[b, :, fresh] = np.inf
            raise ValueError(f"({x}, {y}) km cannot be reached from every base and source")
        self._check_slots(b, new)
        self.hf[b, k, HX], self.hf[b, k, HY] = x, y
        self.hf[b, k, INTENSITY] = self.hf[b, k, I_APPEAR] = intensity
        self.hi[b, k, PRIORITY] = priority
        self.hi[b, k, APPEAR_STEP] = step
        self.injected[b] += 1
        return k

    def fail_now(self, b: int, i: int, repair_steps: int) -> None:
        """UAV i fails at the current step, as a drawn failure would have struck in the step just
        run: it flies home, and is repaired for `repair_steps` steps after landing; the step's
        event, failure count and the UAV-step counts read as the kernel would have left them."""
        ui, ei, prm = self.ui, self.ei, self.params
        was_operational = ui[b, i, FAILED] == 0
        was_standby = ui[b, i, STATUS] == ST_STANDBY
        tmp = np.zeros((self.wp.shape[2], 2))
        strike(b, i, repair_steps, self.uf, ui, ei, self.geo, self.wp, tmp)
        if ui[b, i, AT_BASE] != 0:  # the kernel ticks a repair begun on the ground in the same step
            if ui[b, i, REPAIR_LEFT] <= 0:
                ui[b, i, FAILED] = 0
            else:
                ui[b, i, REPAIR_LEFT] -= 1
        elif repair_steps != int(prm[P_REPAIR_STEPS]):
            self.repair_due[b, i] = repair_steps
        ei[b, FAILURES] += 1
        self.so[b, i, SO_FAILED] = 1
        self._fire(b, EV_FAIL)
        if ei[b, N_ACTIVE] > 0 and was_operational:  # the kernel counted it operational this step
            ei[b, OP_STEPS] -= 1
            ei[b, IDLE_STEPS] -= int(was_standby)
        ui[b, i, STATUS] = _status(b, i, ui)

    def _fire(self, b: int, cause: int) -> None:
        ei = self.ei
        if ei[b, EV_STEP + cause] == 0:
            ei[b, EV_STEP + cause] = 1
            ei[b, EV_TOTAL + cause] += 1
        if ei[b, EVENT_NOW] == 0:
            ei[b, EVENT_NOW] = 1
            ei[b, EVENT_STEPS] += 1

    def _own_repairs(self) -> None:
        """An injected failure's repair time replaces the scenario's once the UAV has landed (the
        kernel started the scenario's repair at landing and ticked it once)."""
        landed = (self.repair_due >= 0) & (self.so[:, :, SO_LANDED] != 0)
        for b, i in zip(*np.nonzero(landed)):
            self.ui[b, i, REPAIR_LEFT] += self.repair_due[b, i] - int(self.params[P_REPAIR_STEPS])
            self.repair_due[b, i] = -1

    def hotspots_in_episode(self, b: int) -> np.ndarray:
        """The hotspot identities of the episode so far: the layout's, and injected fires once they
        have appeared. The rest (kept free, or a fire scheduled for later) are not part of it, so the
        trajectory hash leaves them out: the same injections give the same hash whether they came in
        a file before the start or by request during the episode."""
        appear = self.hi[b, :, APPEAR_STEP]
        return np.flatnonzero((np.arange(self.n_hotspots) < self.n_scheduled)
                              | ((appear >= 0) & (appear <= self.ei[b, T])))

    # ------------------------------------------------------------------ views
    def site_index(self, kind: str, index: int) -> int:
        """Row of a base, source or hotspot in the site tables (`site_dist` etc.)."""
        offset = {"base": 0, "source": self.n_bases, "hotspot": self.n_bases + self.n_sources}[kind]
        return offset + index

    @property
    def done(self) -> np.ndarray:
        return self.ei[:, ENV_DONE] != 0

    @property
    def t(self) -> np.ndarray:
        return self.ei[:, T]

    def event_causes(self, b: int = 0) -> list[str]:
        """The causes of E_t that fired in environment b's last step."""
        return [name for c, name in enumerate(EVENT_NAMES) if self.ei[b, EV_STEP + c]]

    def idle_commands(self) -> np.ndarray:
        cmd = np.zeros((self.batch_size, self.n_uav, 2), np.int64)
        cmd[:, :, 0] = CONTINUE
        return cmd
