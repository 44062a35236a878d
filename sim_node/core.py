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

# --- UAV status codes (ordered mission phases, as the CCA observes them) -----------------------
STATUS_NAMES = ("standby", "to_water", "scooping", "to_hotspot", "at_hotspot", "returning",
                "holding", "failed_returning", "repairing")
(ST_STANDBY, ST_TO_WATER, ST_SCOOPING, ST_TO_HOTSPOT, ST_AT_HOTSPOT, ST_RETURNING, ST_HOLDING,
 ST_FAILED, ST_REPAIRING) = range(9)

# --- event causes (paper §4.4; docs/assumptions.md, 'Events') ----------------------------------
EVENT_NAMES = ("new_hotspot", "uav_failure", "low_fuel", "spread_rate")
EV_NEW, EV_FAIL, EV_FUEL, EV_RATE = range(4)

# --- field indices of the packed arrays --------------------------------------------------------
# UAV floats (B, N, .)
UX, UY, FUEL, WATER, UAV_FUEL_USED = range(5)
# UAV ints (B, N, .)
(HOME, TASK, TARGET, DONE, FAILED, REPAIR_LEFT, AT_BASE, AT_SOURCE, AT_HOT, IN_NOFLY, FUEL_ARMED,
 WP_N, WP_I, STATUS, UAV_DROPS) = range(15)
# hotspot floats (B, H, .)
HX, HY, INTENSITY, BURNED, I_APPEAR = range(5)
# hotspot ints (B, H, .)
PRIORITY, APPEAR_STEP, FIRST_DROP, PRESENT = range(4)
# env floats (B, .)
(WIND, WIND_DIR, FUEL_TOTAL, WATER_DROPPED, SUM_I, DENOM_I, INIT_I, LANDING_FUEL_MIN,
 AGG_I) = range(9)
# env ints (B, .)
(SEED, T, ENV_DONE, TIMED_OUT, PLANNED, DROPS, EFFECTIVE, SEP_VIOL, NOFLY_VIOL, IDLE_STEPS, OP_STEPS,
 ARRIVALS, FAILURES, EVENT_STEPS, EVENT_NOW, RATE_ARMED, LANDINGS, N_POLY, N_NODES,
 N_ACTIVE, N_BASES, N_SOURCES) = range(22)
N_CAUSES = 4
EV_STEP = 22    # EV_STEP + cause: 1 when that cause fired in the last step
EV_TOTAL = 26   # EV_TOTAL + cause: how often it fired in the episode
ARRIVALS_SKIPPED = 30  # arrivals that found no unused hotspot slot
EI_LEN = 31
# per-step outputs, UAV ints (B, N, .): what happened to each UAV in the last step
SO_REFUSED, SO_DROP_HOT, SO_SCOOPED, SO_LOW_FUEL, SO_NOFLY, SO_SEP, SO_LANDED, SO_FAILED = range(8)
# per-step outputs, UAV floats (B, N, .)
SOF_FUEL, SOF_DIST = range(2)

# --- scalar parameters, packed once from the scenario -------------------------------------------
(P_DT, P_STEP_KM, P_FUEL_PER_KM, P_FUEL_CAP, P_WATER_CAP, P_RESERVE, P_SCOOP, P_Q_THRESH, P_I_SAFE,
 P_ETA, P_SPREAD_P, P_GROWTH, P_BURN, P_SPREAD_ON, P_SEP, P_FAIL_P, P_REPAIR_STEPS, P_LOW_FUEL,
 P_NEW_HOT_I, P_RATE, P_RATE_WINDOW, P_WIND_MEAN, P_WIND_FLUCT, P_WIND_CHANGE, P_WIND_DIR,
 P_WIND_JIT, P_CELL_KM, P_MAX_PER_HOT, P_STEP_LIMIT, P_P_BASE, P_P_WIND, P_P_SLOPE, P_P_MAX,
 P_SLOPE, P_PER_HOT_BY_I, P_SLOT_CAP) = range(36)
N_PARAMS = 36
FUEL_TOL = 1e-6  # kg; rounding slack in the sortie fuel rule
ARRIVE_TOL_KM = 1e-9


class Geo(NamedTuple):
    """One batch's airspace and site path tables, passed to the kernels as one argument (numba
    takes a named tuple and reads its fields by name). Sites are bases, then sources, then hotspots."""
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
def site_of(b, i, ui, n_bases, n_src):
    """The fixed site UAV i is at (index into the site tables), or -1 when between sites."""
    if ui[b, i, AT_BASE] != 0:
        return ui[b, i, HOME]
    if ui[b, i, AT_SOURCE] >= 0:
        return n_bases + ui[b, i, AT_SOURCE]
    if ui[b, i, AT_HOT] >= 0:
        return n_bases + n_src + ui[b, i, AT_HOT]
    return -1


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
    a = site_of(b, i, ui, ei[b, N_BASES], ei[b, N_SOURCES])
    if a >= 0:
        return geometry.site_path(a, target_site, sites[b], geo.nodes[b], ei[b, N_NODES], geo.gnxt[b],
                                  geo.site_see[b], geo.site_node[b], geo.site_first[b],
                                  geo.site_dist[b], geo.site_clear[b], out_wp)
    return geometry.shortest_path(x, y, tx, ty, geo.infl[b], geo.poly_n[b], ei[b, N_POLY], geo.nodes[b],
                                  geo.node_ok[b], ei[b, N_NODES], geo.gdist[b], geo.gnxt[b], out_wp)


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
        if prm[P_FUEL_PER_KM] * (length + site_dist[b, n_bases + target, home]) > usable:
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
        if prm[P_FUEL_PER_KM] * (length + site_dist[b, n_bases + n_src + target, home]) > usable:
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
def _fly(b, i, prm, uf, ui, ei, wp, raster, poly_box, so):
    """Advance along the waypoints by one step's distance. Returns (km flown, arrived)."""
    budget = prm[P_STEP_KM]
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


@njit(cache=True)
def step_kernel(commands, prm, uf, ui, hf, hi, sf, ef, ei, refusals, so, sof, geo, wp, raster,
                poly_box, ring_inc, ring_agg, n_uav, n_src, n_hot):
    n_env = uf.shape[0]
    tmp = np.zeros((wp.shape[2], 2))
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

        # 2. one step of each macro-action
        for i in range(n_uav):
            task = ui[b, i, TASK]
            if task < 0 or ui[b, i, DONE] != 0:
                continue
            if task == GOTO_WATER or task == GOTO_HOTSPOT or task == RETURN:
                flown, arrived = _fly(b, i, prm, uf, ui, ei, wp, raster, poly_box, so)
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
        sep2 = prm[P_SEP] * prm[P_SEP]
        for i in range(n_uav):
            if ui[b, i, AT_BASE] != 0:
                continue
            for j in range(i + 1, n_uav):
                if ui[b, j, AT_BASE] != 0:
                    continue
                dx = uf[b, i, UX] - uf[b, j, UX]
                dy = uf[b, i, UY] - uf[b, j, UY]
                if dx * dx + dy * dy < sep2:
                    ei[b, SEP_VIOL] += 1
                    so[b, i, SO_SEP] += 1
                    so[b, j, SO_SEP] += 1
        for i in range(n_uav):
            ei[b, NOFLY_VIOL] += so[b, i, SO_NOFLY]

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
        self.home = np.repeat(np.arange(M), sc.uav.per_base)
        self.uf = np.zeros((B, N, 5))
        self.ui = np.zeros((B, N, 15), np.int64)
        self.hf = np.zeros((B, H, 5))
        self.hi = np.zeros((B, H, 4), np.int64)
        self.sf = np.zeros((B, S, 3))
        self.ef = np.zeros((B, 9))
        self.ei = np.zeros((B, EI_LEN), np.int64)
        self.refusals = np.zeros((B, N_REASONS), np.int64)
        self.so = np.zeros((B, N, 8), np.int64)
        self.sof = np.zeros((B, N, 2))
        NS = M + S + H  # sites: bases, sources, hotspots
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
        self.geo = Geo(self.infl, self.poly_n, self.nodes, self.node_ok, self.gdist, self.gnxt,
                       self.sites, self.site_see, self.site_node, self.site_first, self.site_dist,
                       self.site_clear)
        self.wp = np.zeros((B, N, NN + 2, 2))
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
        known = np.zeros(self.sites.shape[1], np.bool_)
        known[:layout_sites] = True  # an injected fire's paths are added when it is scheduled
        self.site_dist[b, layout_sites:, :] = np.inf
        self.site_dist[b, :, layout_sites:] = np.inf
        self.fill_site_tables(b, known, known)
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
        initial = float(lay.intensity[lay.appear_step == 0].sum())
        self.ef[b, INIT_I] = initial
        self.ef[b, DENOM_I] = initial
        self.ef[b, SUM_I] = initial  # the t = 0 term of J_fire
        self.ef[b, AGG_I] = initial
        self.ef[b, LANDING_FUEL_MIN] = np.inf
        self.ef[b, WIND], self.ef[b, WIND_DIR] = _wind(seed, 0, prm)
        self.ring_inc[b] = 0.0
        self.ring_agg[b] = 0.0
        self.wp[b] = 0.0
        self.ring_agg[b, 0] = initial
        self.ei[b, N_ACTIVE] = int((lay.appear_step == 0).sum())
        self.so[b] = 0
        self.so[b, :, SO_DROP_HOT] = -1
        self.sof[b] = 0.0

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
                    self.poly_box, self.ring_inc, self.ring_agg, self.n_uav, self.n_sources, self.n_hotspots)
        if (self.repair_due >= 0).any():
            self._own_repairs()

    # ------------------------------------------------------------------ injected events (issue 13)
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
        known = np.zeros(self.sites.shape[1], np.bool_)
        known[:site + 1] = True
        fresh = np.zeros_like(known)
        fresh[site] = True
        self.sites[b, site] = (x, y)
        self.fill_site_tables(b, known, fresh)
        if not np.isfinite(self.site_dist[b, site, :self.n_bases + self.n_sources]).all():
            self.site_dist[b, site, :] = self.site_dist[b, :, site] = np.inf
            raise ValueError(f"({x}, {y}) km cannot be reached from every base and source")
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
