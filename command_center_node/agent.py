"""The command-centre agent: hears the layout, world states and the BA summaries, decides every
60 s and at once on an event, and publishes the complete hotspot -> base assignment (paper §3.3.1).
No ROS here: the node (node.py) and the in-process bus host this same class."""

from __future__ import annotations

import numpy as np

from command_center_node import cca as CCA
from firefight_msgs_json import BaSummary, CcaAssignment, EpisodeLayout, WorldState
from firefight.levels.agent import Agent, Turn, ba_decides, cca_decides


class CommandCentreAgent(Agent):
    level = "cca"

    def __init__(self, scenario, levels, policy=None, greedy=True, boot_id=1):
        super().__init__("cca", 0, scenario, levels, policy, greedy, boot_id)
        self.n_bases, self.n_hot = scenario.n_bases, scenario.n_hotspots_total

    def reset(self, layout: EpisodeLayout) -> None:
        super().reset(layout)
        self.assigned = np.full(self.n_hot, -1, np.int64)   # the assignment in force
        self.base_avail = np.ones(self.n_bases)              # from each base's latest summary
        self.summary_step = np.full(self.n_bases, -1, np.int64)
        self.ba_last = -1                                    # the last BA decision step before this one
        self.last_action = np.full(self.caps.hotspots, -1, np.int64)
        self.slots: CCA.CcaObservation | None = None

    def receive(self, msg) -> None:
        if isinstance(msg, WorldState):
            if self.t >= 0 and ba_decides(self.levels.intervals, self.t, self.event, self.event_before):
                self.ba_last = self.t
            self.receive_world(msg)
        elif isinstance(msg, BaSummary):
            j = msg.base
            if not 0 <= j < self.n_bases:
                raise ValueError(f"{msg.SCHEMA}: field `$.base` is {j}, there are {self.n_bases} bases")
            self.base_avail[j] = msg.available / max(1, msg.uavs)
            self.summary_step[j] = msg.step

    def deciding(self) -> bool:
        return cca_decides(self.levels.intervals, self.t, self.event)

    def observe(self) -> Turn | None:
        if not self.deciding():
            return None
        for j in np.flatnonzero(self.summary_step < self.ba_last):
            self.fallback(f"no summary from ba_{j} since step {self.summary_step[j]}; reading that one")
        t_frac = self.t / self.scenario.step_limit
        self.slots = CCA.observe(self.view, self.caps, self.levels.normalisation.intensity, self.base_avail,
                                 t_frac, cluster_seed=(self.seed, self.t))
        mask = self.slots.mask
        self.turn = Turn("cca", 0, self.slots.obs, mask, not mask.any())
        return self.turn

    def check(self, action) -> None:
        turn = self._turn_for_action(action)
        if action is not None:
            a = np.asarray(action, np.int64)
            K, M = self.caps.hotspots, self.caps.bases
            heads = turn.mask.reshape(K, M)
            if a.shape != (K,):
                raise ValueError(f"cca: action has shape {a.shape}, expected ({K},)")
            for s in range(K):
                ok = (a[s] == -1) if not heads[s].any() else (0 <= a[s] < M and heads[s, a[s]])
                if not ok:
                    raise ValueError(f"cca: slot {s} -> base {a[s]} is masked out")

    def act(self, action) -> list:
        """Apply the per-slot base choices (None: nothing to assign) and publish the complete
        assignment in force."""
        self.check(action)
        if action is not None:
            a = np.asarray(action, np.int64)
            self.last_action = a
            self.assigned = CCA.decode(a, self.slots, self.n_hot)
        self.turn = None
        active = np.flatnonzero(self.assigned >= 0)
        return [self.outbox.make(CcaAssignment, self.t, episode_id=self.view.episode_id,
                                 hotspot_id=active.tolist(), base=self.assigned[active].tolist())]
