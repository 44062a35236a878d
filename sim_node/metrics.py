"""Episode metrics, one definition for every method (paper §2.3 for J and containment; docs/assumptions.md, 'Metric definitions').

Keys are snake_case and carry their unit. Definitions the paper does not give are ours and listed in
docs/assumptions.md: response time, idle ratio, effective drop, the dynamic containment denominator,
separation conflicts counted per encounter.
"""

from __future__ import annotations

import math

import numpy as np

from sim_node import core as C


def episode_metrics(sim: C.FireFightSim, b: int = 0) -> dict:
    """Metrics of environment b of `sim` (meaningful once it is done; partial before)."""
    sc = sim.scenario
    ei, ef = sim.ei[b], sim.ef[b]
    dt_min = sc.time.dt_s / 60.0
    t_final = int(ei[C.T])
    present = sim.hi[b, :, C.PRESENT] != 0
    intensity = sim.hf[b, :, C.INTENSITY]
    appear = sim.hi[b, :, C.APPEAR_STEP]
    first = sim.hi[b, :, C.FIRST_DROP]
    # response: appearance -> first drop; a hotspot never reached counts until the episode end
    reached = np.where(first >= 0, first, t_final)
    response = (reached - appear)[present] * dt_min
    final_i = float(intensity[present].sum())
    j_time = t_final * dt_min
    j_fire = ef[C.SUM_I] * dt_min / max(1.0, ef[C.INIT_I])
    j_cost = ef[C.FUEL_TOTAL] / 1000.0
    w = sc.objective
    containment = 100.0 * (1.0 - final_i / ef[C.DENOM_I]) if ef[C.DENOM_I] > 0 else 100.0
    landing_min = float(ef[C.LANDING_FUEL_MIN])
    return {
        "suite": sc.name,
        "seed": int(ei[C.SEED]),
        "flight_mode": "planned" if ei[C.PLANNED] else "direct",
        "steps": t_final,
        "timed_out": bool(ei[C.TIMED_OUT]),
        "mission_time_min": j_time,
        "J": w.w_time * j_time + w.w_fire * j_fire + w.w_cost * j_cost,
        "J_time": j_time,
        "J_fire": float(j_fire),
        "J_cost": j_cost,
        "containment_pct": float(min(100.0, max(0.0, containment))),
        "response_time_min": float(response.mean()) if response.size else 0.0,
        "burned_area_km2": float(sim.hf[b, present, C.BURNED].sum()),
        "idle_ratio": float(ei[C.IDLE_STEPS] / ei[C.OP_STEPS]) if ei[C.OP_STEPS] else 0.0,
        "drops": int(ei[C.DROPS]),
        "effective_drops": int(ei[C.EFFECTIVE]),
        "water_dropped_t": float(ef[C.WATER_DROPPED] / 1000.0),
        "fuel_t": j_cost,
        "separation_conflicts": int(ei[C.SEP_CONFLICTS]),
        "separation_exposure_s": float(ef[C.SEP_EXPOSURE_S]),
        "separation_min_km": float(ef[C.SEP_MIN_KM]) if math.isfinite(ef[C.SEP_MIN_KM]) else None,
        "nofly_entries": int(ei[C.NOFLY_ENTRIES]),
        "refused_commands": int(sim.refusals[b, 1:].sum()),
        "refused_by_reason": {C.REFUSAL_NAMES[r]: int(sim.refusals[b, r])
                              for r in range(1, C.N_REASONS) if sim.refusals[b, r]},
        "hotspots_total": int(present.sum()),
        "hotspots_active": int(ei[C.N_ACTIVE]),
        "arrivals": int(ei[C.ARRIVALS]),
        "arrivals_skipped": int(ei[C.ARRIVALS_SKIPPED]),
        "failures": int(ei[C.FAILURES]),
        "event_steps": int(ei[C.EVENT_STEPS]),
        "events_by_cause": {name: int(ei[C.EV_TOTAL + c]) for c, name in enumerate(C.EVENT_NAMES)},
        "landings": int(ei[C.LANDINGS]),
        "min_landing_fuel_kg": landing_min if math.isfinite(landing_min) else None,
        "final_intensity": final_i,
    }
