"""Run one episode of a sim-level policy, with an optional per-step trace and recorded history.

A policy is any callable `policy(sim) -> commands (B, N, 2)` with attributes `name` and
`flight_mode` ("planned" or "direct"). The trajectory hash is SHA-256 over the raw bytes of the
whole state after every step, so equal hashes mean bit-identical trajectories.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim_node import core as C
from sim_node.injections import InjectionError, Link, Schedule
from sim_node.metrics import episode_metrics
from sim_node.scenario import Scenario


@dataclass
class History:
    """Per-step arrays of one environment, for rendering (index 0 = the state after reset)."""
    xy: list = field(default_factory=list)          # (N, 2)
    status: list = field(default_factory=list)      # (N,)
    intensity: list = field(default_factory=list)   # (H,) 0 where not present
    drops: list = field(default_factory=list)       # (N,) hotspot dropped on, -1 none
    water_t: list = field(default_factory=list)     # water dropped so far, t
    fuel_t: list = field(default_factory=list)      # fuel burnt so far, t

    def record(self, sim: C.FireFightSim, b: int) -> None:
        self.xy.append(sim.uf[b, :, [C.UX, C.UY]].T.copy())
        self.status.append(sim.ui[b, :, C.STATUS].copy())
        self.intensity.append(np.where(sim.hi[b, :, C.PRESENT] != 0, sim.hf[b, :, C.INTENSITY], 0.0))
        self.drops.append(sim.so[b, :, C.SO_DROP_HOT].copy())
        self.water_t.append(sim.ef[b, C.WATER_DROPPED] / 1000.0)
        self.fuel_t.append(sim.ef[b, C.FUEL_TOTAL] / 1000.0)

    def arrays(self) -> dict:
        return {k: np.array(getattr(self, k)) for k in ("xy", "status", "intensity", "drops", "water_t", "fuel_t")}


def state_bytes(sim: C.FireFightSim, b: int) -> bytes:
    """The whole state of environment b; of the hotspots, those of the episode so far
    (`FireFightSim.hotspots_in_episode`: identities kept for injected fires are left out until used)."""
    h = sim.hotspots_in_episode(b)
    return b"".join(a.tobytes() for a in (sim.uf[b], sim.ui[b], sim.hf[b, h], sim.hi[b, h], sim.ef[b], sim.ei[b],
                                          sim.refusals[b], sim.so[b], sim.sof[b], sim.wp[b], sim.ring_inc[b],
                                          sim.ring_agg[b], sim.sep.pair_in[b]))


def layout_record(sim: C.FireFightSim, b: int) -> dict:
    lay = sim.layouts[b]
    return {
        "kind": "layout",
        "suite": sim.scenario.name,
        "seed": int(sim.ei[b, C.SEED]),
        "flight_mode": sim.flight_mode,
        "map_side_km": sim.scenario.map.side_km,
        "bases": lay.bases.tolist(),
        "uav_home": sim.home.tolist(),
        "sources": lay.sources.tolist(),
        "source_quality": lay.quality.tolist(),
        "hotspots": lay.hotspots.tolist(),
        "hotspot_priority": lay.priority.tolist(),
        "hotspot_appear_step": lay.appear_step.tolist(),
        "nofly_polygons": [p.tolist() for p in lay.polygons],
    }


def step_record(sim: C.FireFightSim, b: int, commands: np.ndarray) -> dict:
    """What one step did and the state it left, for `--trace` (JSON lines)."""
    t = int(sim.ei[b, C.T])
    present = sim.hi[b, :, C.PRESENT] != 0
    so = sim.so[b]
    return {
        "kind": "step",
        "step": t,
        "commands": commands[b].tolist(),
        "refused": [C.REFUSAL_NAMES[r] if r else None for r in so[:, C.SO_REFUSED]],
        "uav_x": sim.uf[b, :, C.UX].tolist(),
        "uav_y": sim.uf[b, :, C.UY].tolist(),
        "uav_fuel": sim.uf[b, :, C.FUEL].tolist(),
        "uav_water": sim.uf[b, :, C.WATER].tolist(),
        "uav_status": [C.STATUS_NAMES[s] for s in sim.ui[b, :, C.STATUS]],
        "drops": so[:, C.SO_DROP_HOT].tolist(),
        "intensity": np.where(present, sim.hf[b, :, C.INTENSITY], 0.0).tolist(),
        "wind_mps": float(sim.ef[b, C.WIND]),
        "wind_dir_deg": float(sim.ef[b, C.WIND_DIR]),
        "arrivals": np.flatnonzero(present & (sim.hi[b, :, C.APPEAR_STEP] == t)
                                   & (sim.hi[b, :, C.APPEAR_STEP] > 0)).tolist(),
        "failures": np.flatnonzero(so[:, C.SO_FAILED]).tolist(),
        "events": sim.event_causes(b),
    }


@dataclass
class EpisodeResult:
    metrics: dict
    history: History | None
    sim: C.FireFightSim


def run_episode(scenario: Scenario, seed: int, policy, *, trace: str | Path | None = None,
                record: bool = False, injections=()) -> EpisodeResult:
    """With `injections` (sim_node/injections.py): fires and failures only; a sim-level policy has
    no links to cut."""
    links = [i for i in injections if isinstance(i, Link)]
    if links:
        raise InjectionError(f"{policy.name} commands the simulator directly: it has no links to cut "
                             f"({len(links)} link injection(s)); link cuts need the hierarchy")
    sim = C.FireFightSim(scenario, batch_size=1, flight_mode=policy.flight_mode)
    sim.reset([seed])
    schedule = Schedule(scenario, injections)
    schedule.begin(sim)
    digest = hashlib.sha256(state_bytes(sim, 0))
    history = History() if record else None
    if history is not None:
        history.record(sim, 0)
    out = open(trace, "w") if trace else None
    try:
        if out:
            out.write(json.dumps(layout_record(sim, 0)) + "\n")
        while not sim.done[0]:
            commands = policy(sim)
            sim.step(commands)
            schedule.after_step(sim)
            digest.update(state_bytes(sim, 0))
            if history is not None:
                history.record(sim, 0)
            if out:
                out.write(json.dumps(step_record(sim, 0, commands)) + "\n")
    finally:
        if out:
            out.close()
    metrics = episode_metrics(sim, 0)
    metrics["method"] = policy.name
    if injections:
        metrics["injections"] = schedule.summary()
    metrics["trajectory_sha256"] = digest.hexdigest()
    return EpisodeResult(metrics, history, sim)
