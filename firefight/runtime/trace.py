"""The hierarchy's trace, one JSON line per step: what was decided, every message in bus order, the
commands the simulator applied, its refusals and each level's reward (`firefight sim --trace`,
compared by `firefight diff`).

`step_line` writes a line; the in-process runner (firefight/runtime/runner.py) calls it with the bus's
step log. `GraphTrace` rebuilds the same lines from what a simulator hears in the node graph, where
messages arrive in any order: it puts each step's messages in bus order (simulator, CCA, bases,
UAVs; each sender's in (boot_id, seq) order) and computes the rewards from snapshots of the true
simulator taken as it steps, with each UAV's task read from its status (the task it holds) and the
CCA's assignment from its messages; the messages a cut link dropped from the world state's
`links_cut` (the simulator hears every topic, cut or not). So a graph run and an in-process run of
the same episode give identical traces but for the transport fields, which `firefight diff` ignores.
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import msgspec
import numpy as np

from firefight_msgs_json import BaSummary, CcaAssignment, EpisodeLayout, UavCommand, UavStatus, WorldState
from firefight.levels.agent import ba_decides, cca_decides
from firefight.runtime.centralised import RewardModel
from firefight.runtime.links import receivers
from sim_node.injections import link_name


def message_record(msg) -> dict:
    return msgspec.to_builtins(msg)


def step_line(step: int, decided: dict, messages: list, dropped: list, commands, refused, rewards: dict) -> dict:
    """One trace line; `dropped` holds (message, receiver) pairs of cut links."""
    return {
        "step": step,
        "decided": decided,
        "messages": [message_record(m) for m in messages],
        "dropped": [[message_record(m), rx] for m, rx in dropped],
        "commands": np.asarray(commands).tolist(),
        "refused": np.asarray(refused).tolist(),
        "rewards": {"cca": float(rewards["cca"]), "ba": np.asarray(rewards["ba"]).tolist(),
                    "ua": np.asarray(rewards["ua"]).tolist()},
    }


_SNAPSHOT_ARRAYS = ("uf", "ui", "hf", "hi", "ef", "so", "sof")


def _snapshot(sim) -> SimpleNamespace:
    """What RewardModel reads of the simulator, copied (the simulator moves on before the step's
    messages are all in)."""
    snap = SimpleNamespace(**{k: getattr(sim, k).copy() for k in _SNAPSHOT_ARRAYS})
    for k in ("params", "site_dist", "n_bases", "n_sources", "n_hotspots", "n_uav"):
        setattr(snap, k, getattr(sim, k))
    return snap


class GraphTrace:
    """The simulator node's recorder: `published` for its own messages, `heard` for every agent
    message it hears, `stepped` after each simulator step; `lines()` once the episode is over."""

    def __init__(self, scenario, levels, sim):
        self.levels, self.sim = levels, sim
        self.n_bases, self.n_uav = scenario.n_bases, scenario.n_uavs
        self.home = scenario.uav_homes
        self.rewards = RewardModel(levels, scenario)
        self.rank = {"sim": 0, "cca": 1}
        self.rank.update({f"ba_{j}": 2 + j for j in range(self.n_bases)})
        self.rank.update({f"uav_{i}": 2 + self.n_bases + i for i in range(self.n_uav)})
        self.episode = None

    def start(self, published: list) -> None:
        """A new episode: the messages of the reset (layout, world state 0, ...)."""
        layout = next(m for m in published if isinstance(m, EpisodeLayout))
        self.episode = layout.episode_id
        self.messages: dict[int, list] = {}
        self.events: dict[int, bool] = {}
        self.commands: list = []
        self.snapshots = [_snapshot(self.sim)]
        self.published(published)

    def published(self, msgs: list) -> None:
        for m in msgs:
            if isinstance(m, WorldState):
                if m.done:  # the final world state belongs to no step line
                    continue
                self.events[m.step] = bool(m.events)
            self.messages.setdefault(m.step, []).append(m)

    def heard(self, msg) -> None:
        if self.episode is not None and getattr(msg, "episode_id", None) == self.episode:
            self.messages.setdefault(msg.step, []).append(msg)

    def stepped(self, commands: np.ndarray) -> None:
        self.commands.append(commands[0].copy())
        self.snapshots.append(_snapshot(self.sim))

    # ------------------------------------------------------------------ completeness
    def expected(self, t: int) -> int:
        """How many messages step t holds when every agent spoke (docs/interfaces.md, topic map)."""
        iv = self.levels.intervals
        e, e_before = self.events.get(t, False), self.events.get(t - 1, False)
        n = (2 if t == 0 else 1) + e                              # (layout,) world state (, event)
        n += cca_decides(iv, t, e)                                 # the assignment
        n += ba_decides(iv, t, e, e_before) * (self.n_uav + self.n_bases)  # every task, every summary
        return n + 2 * self.n_uav                                  # every command and status

    def missing(self) -> int:
        """Messages not yet heard, over the steps the simulator has stepped."""
        return sum(max(0, self.expected(t) - len(self.messages.get(t, []))) for t in range(len(self.commands)))

    # ------------------------------------------------------------------ lines
    def _order(self, m) -> tuple:
        return (self.rank.get(m.sender, len(self.rank)), m.boot_id, m.seq)

    def lines(self) -> list[dict]:
        out = []
        assigned = np.full(self.sim.n_hotspots, -1, np.int64)
        tasks = np.full(self.n_uav, -1, np.int64)
        for t, commands in enumerate(self.commands):
            msgs = sorted(self.messages.get(t, []), key=self._order)
            decided = {}
            cca = [m for m in msgs if isinstance(m, CcaAssignment)]
            bases = sorted({m.base for m in msgs if isinstance(m, BaSummary)})
            uavs = sorted({m.uav for m in msgs if isinstance(m, UavCommand)})
            if cca:
                decided["cca"] = [0]
            if bases:
                decided["ba"] = bases
            if uavs:
                decided["ua"] = uavs
            tasks_before = tasks.copy()
            for m in msgs:
                if isinstance(m, UavStatus):
                    tasks[m.uav] = m.hotspot
                elif isinstance(m, CcaAssignment):
                    assigned[:] = -1
                    assigned[m.hotspot_id] = m.base
            world = next(m for m in msgs if isinstance(m, WorldState))
            dropped = [(m, rx) for m in msgs for rx in receivers(m, self.n_bases, self.n_uav)
                       if world.links_cut and link_name(m.sender, rx) in world.links_cut]
            before, after = self.snapshots[t], self.snapshots[t + 1]
            start = self.rewards.start(before, 0, tasks_before)
            r_cca, r_ba, r_ua = self.rewards.step(after, 0, start, assigned, tasks)
            out.append(step_line(t, decided, msgs, dropped, commands, after.so[0, :, 0],
                                 {"cca": r_cca, "ba": r_ba, "ua": r_ua}))
        return out

    def write(self, path) -> None:
        with open(path, "w") as f:
            for line in self.lines():
                f.write(json.dumps(line) + "\n")
