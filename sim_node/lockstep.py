"""The simulator node's stepping rule, without ROS (the node, `sim_node/node.py`, calls it from its
callbacks and timers; tests drive it directly).

Two modes:
- `lockstep`: step t advances as soon as every UAV's command of step t has arrived; after
  `timeout_s` of wall-clock time without them it advances anyway, the missing UAVs keep the
  command in force (the simulator continues their macro-action), and the timeout is recorded
  with the missing UAVs (SimulatorHost counts the misses).
- `realtime`: one step every `dt_s / factor` seconds of wall-clock time, with the commands that
  have arrived by then.

    lock = Lockstep(host, "lockstep", timeout_s=5.0)
    out = lock.start(seed, now)           # the messages to publish: layout, world state 0, event?
    lock.published(now)                   # when they went out: the tick's latency starts here
    lock.hear(command, now)               # every UavCommand heard
    if lock.due(now): out = lock.advance(now)

Per tick it records the latency from publishing the world state to having every UAV's command
(the node graph's round trip).
"""

from __future__ import annotations

import hashlib

import numpy as np

from firefight_msgs_json import UavCommand
from sim_node.episode import state_bytes
from sim_node.host import SimulatorHost
from sim_node.metrics import episode_metrics

MODES = ("lockstep", "realtime")


class Lockstep:
    def __init__(self, host: SimulatorHost, mode: str = "lockstep", timeout_s: float = 5.0,
                 realtime_factor: float = 1.0):
        if mode not in MODES:
            raise ValueError(f"mode is {mode!r}, expected one of {', '.join(MODES)}")
        if not timeout_s > 0:
            raise ValueError(f"timeout_s is {timeout_s}, expected > 0")
        if not realtime_factor > 0:
            raise ValueError(f"realtime_factor is {realtime_factor}, expected > 0")
        self.host, self.mode, self.timeout_s = host, mode, timeout_s
        self.period_s = host.scenario.time.dt_s / realtime_factor
        self.running = False

    @property
    def t(self) -> int:
        return self.host.t

    @property
    def done(self) -> bool:
        return self.host.done

    def start(self, seed: int, now: float) -> list:
        out = self.host.reset(seed)
        self.digest = hashlib.sha256(state_bytes(self.host.sim, 0))
        self.pending: list[UavCommand] = []
        self.valid: set[int] = set()
        self.timeouts: list[tuple[int, list[int]]] = []   # (step, UAVs whose command was missing)
        self.latency_s: list[float] = []                  # per complete tick: world published -> all commands
        self.started_at = self.published_at = self.completed_at = now
        self.turnaround_s: list[float] = []               # per complete tick: all commands -> next world published
        self.ended_at = None
        self.running = True
        return out

    def published(self, now: float) -> None:
        if self.completed_at > self.published_at:
            self.turnaround_s.append(now - self.completed_at)
        self.published_at = now

    def _fits(self, msg: UavCommand) -> bool:
        """The host's own rule for a command of this step (sim_node/host.py)."""
        return (msg.episode_id == self.host.layout.episode_id and msg.step == self.t
                and 0 <= msg.uav < self.host.sim.n_uav and msg.uav not in self.valid)

    def hear(self, msg: UavCommand, now: float) -> bool:
        """A command, whatever its step (the host refuses and counts one that does not fit); True if
        it is one of this step's."""
        if not self.running:
            return False
        self.pending.append(msg)
        if not self._fits(msg):
            return False
        self.valid.add(msg.uav)
        if self.complete:
            self.latency_s.append(now - self.published_at)
            self.completed_at = now
        return True

    @property
    def complete(self) -> bool:
        return len(self.valid) == self.host.sim.n_uav

    def deadline(self) -> float:
        return self.published_at + (self.timeout_s if self.mode == "lockstep" else self.period_s)

    def due(self, now: float) -> bool:
        if not self.running:
            return False
        if self.mode == "lockstep" and self.complete:
            return True
        return now >= self.deadline()

    def advance(self, now: float) -> list:
        """Step with the commands heard; the messages to publish (the next world state, ...)."""
        missing = sorted(set(range(self.host.sim.n_uav)) - self.valid)
        if missing and self.mode == "lockstep":
            self.timeouts.append((self.t, missing))
        out = self.host.step(self.pending)
        self.digest.update(state_bytes(self.host.sim, 0))
        self.pending, self.valid = [], set()
        if self.host.done:
            self.running = False
            self.ended_at = now
        return out

    def metrics(self, method: str) -> dict:
        """The episode's metrics as `firefight sim` reports them (firefight/runtime/runner.py)."""
        m = episode_metrics(self.host.sim, 0)
        m["method"] = method
        if self.host.schedule.items:
            m["injections"] = self.host.schedule.summary()
        m["trajectory_sha256"] = self.digest.hexdigest()
        return m

    def stats(self) -> dict:
        """The transport's figures for the episode (docs/interfaces.md, 'Lockstep')."""
        lat = np.array(self.latency_s) * 1000.0
        return {
            "mode": self.mode,
            "lockstep_timeouts": len(self.timeouts),
            "timeouts": [{"step": s, "missing_uavs": m} for s, m in self.timeouts],
            "missed_commands": self.host.missed,
            "rejected_commands": self.host.rejected,
            "ticks": len(self.latency_s),
            "tick_latency_ms_median": float(np.median(lat)) if lat.size else None,
            "tick_latency_ms_p99": float(np.percentile(lat, 99)) if lat.size else None,
            "tick_latency_ms_mean": float(lat.mean()) if lat.size else None,
            "step_turnaround_ms_mean": float(np.mean(self.turnaround_s) * 1000) if self.turnaround_s else None,
            "episode_wall_s": (self.ended_at - self.started_at) if self.ended_at is not None else None,
        }
