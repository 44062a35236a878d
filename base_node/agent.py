"""A base agent (one per base): hears the layout, world states, the CCA's assignments and its
UAVs' status; decides every 20 s, at an event step and the step after it; publishes each of its
UAVs' complete task and a summary for the CCA (paper §3.3.1). No ROS here: the node (node.py) and
the in-process bus host this same class."""

from __future__ import annotations

import numpy as np

from base_node import ba as BA
from firefight_msgs_json import BaSummary, BaTask, CcaAssignment, EpisodeLayout, UavStatus, WorldState
from firefight.levels.agent import Agent, Turn, ba_decides, cca_decides
from sim_node import core as C


class BaseAgent(Agent):
    level = "ba"

    def __init__(self, base_id, scenario, levels, policy=None, greedy=True, boot_id=1):
        super().__init__(f"ba_{base_id}", base_id, scenario, levels, policy, greedy, boot_id)
        self.n_uav, self.n_hot = scenario.n_uavs, scenario.n_hotspots_total

    def reset(self, layout: EpisodeLayout) -> None:
        super().reset(layout)
        self.mine = np.flatnonzero(self.view.home == self.id)      # its UAVs, from the layout
        self.assigned = np.full(self.n_hot, -1, np.int64)         # the CCA's assignment as last heard
        self.assignment_step = -1                                  # ... and the step it was made
        self.tasks = np.full(self.n_uav, -1, np.int64)            # its UAVs' tasks (by UAV id)
        self.task_drops = np.zeros(self.n_uav, np.int64)          # their drop counts when tasked
        self.status: dict[int, UavStatus] = {}                     # last status of each of its UAVs
        self.last_action = None

    def receive(self, msg) -> None:
        if isinstance(msg, WorldState):
            self.receive_world(msg)
        elif isinstance(msg, CcaAssignment):
            bad = [k for k in msg.hotspot_id if k >= self.n_hot] + [m for m in msg.base if m >= self.scenario.n_bases]
            if bad:
                raise ValueError(f"{msg.SCHEMA}: hotspot id or base {bad[0]} out of range")
            self.assigned[:] = -1
            self.assigned[msg.hotspot_id] = msg.base
            self.assignment_step = msg.step
        elif isinstance(msg, UavStatus):
            if msg.uav not in self.mine:
                raise ValueError(f"{msg.SCHEMA}: field `$.uav` is {msg.uav}, not a UAV of base {self.id}")
            self.status[msg.uav] = msg  # monitoring only: decisions read the world state

    def restore(self, msg: UavStatus) -> None:
        """A restarted base takes one UAV's task in force back from that UAV's latest status: its
        own BaTask writers died with it, the UAV's status carries the task it holds and the drop
        count it was given with (docs/interfaces.md, 'Restarts')."""
        if msg.uav not in self.mine:
            raise ValueError(f"{msg.SCHEMA}: field `$.uav` is {msg.uav}, not a UAV of base {self.id}")
        if not -1 <= msg.hotspot < self.n_hot:
            raise ValueError(f"{msg.SCHEMA}: field `$.hotspot` is {msg.hotspot}, out of range")
        self.tasks[msg.uav], self.task_drops[msg.uav] = msg.hotspot, msg.drops_at_tasking

    def deciding(self) -> bool:
        return ba_decides(self.levels.intervals, self.t, self.event, self.event_before)

    def observe(self) -> Turn | None:
        if not self.deciding():
            return None
        if cca_decides(self.levels.intervals, self.t, self.event) and self.assignment_step < self.t:
            self.fallback(f"no assignment from the CCA; allocating within the last one (step {self.assignment_step})")
        view, caps, sc = self.view, self.caps, self.scenario
        BA.end_tasks(0, self.id, self.assigned, self.tasks, self.task_drops, view.params, view.ui, view.hf,
                     view.hi, self.n_uav)
        obs = np.zeros(caps.ba_obs)
        mask = np.zeros(caps.ba_heads, np.bool_)
        self.uav_slot = np.zeros(caps.ba_uavs, np.int64)
        self.hot_slot = np.zeros(caps.ba_hotspots, np.int64)
        pending = np.zeros(caps.ba_hotspots, np.bool_)
        self.n_avail, _ = BA.ba_features(0, self.id, self.assigned, self.tasks, view.params, view.uf, view.ui,
                                         view.hf, view.hi, view.sf, view.sites, self.n_uav, view.n_sources,
                                         self.n_hot, sc.map.side_km, self.levels.normalisation.intensity,
                                         self.t / sc.step_limit, caps.ba_hotspots, caps.ba_uavs,
                                         caps.ba_sources, obs, mask, self.uav_slot, self.hot_slot, pending)
        self.pending = self.hot_slot[pending]
        self.turn = Turn("ba", self.id, obs.astype(np.float32), mask, not mask.any())
        return self.turn

    def check(self, action) -> None:
        turn = self._turn_for_action(action)
        if action is not None:
            u, h = int(action[0]), int(action[1])
            n = self.caps.ba_uavs
            if not (0 <= u < n and turn.mask[u] and 0 <= h < self.caps.ba_hotspots and turn.mask[n + h]):
                raise ValueError(f"{self.name}: action (uav slot {u}, hotspot slot {h}) is masked out")

    def act(self, action) -> list:
        """Task one available UAV with one pending hotspot (None: the null action), then publish
        every UAV's task in force and the summary."""
        self.check(action)
        pending = self.pending
        if action is not None:
            u, h = int(action[0]), int(action[1])
            i, k = self.uav_slot[u], self.hot_slot[h]
            self.tasks[i] = k
            self.task_drops[i] = self.view.ui[0, i, C.UAV_DROPS]
            pending = pending[pending != k]
            self.last_action = (u, h)
        else:
            self.last_action = None
        self.turn = None
        out = [self.outbox.make(BaTask, self.t, episode_id=self.view.episode_id, base=self.id, uav=int(i),
                                hotspot=int(self.tasks[i]), drops_at_tasking=int(self.task_drops[i]))
               for i in self.mine]
        out.append(self.summary(pending, self.n_avail - (action is not None)))
        return out

    def summary(self, pending: np.ndarray, available_after: int) -> BaSummary:
        """Its resource state; the pending hotspots are reported as unserved when no UAV is left."""
        view, mine = self.view, self.mine
        failed = int(view.ui[0, mine, C.FAILED].sum())
        available = int(((view.ui[0, mine, C.FAILED] == 0) & (self.tasks[mine] < 0)).sum())
        unserved = pending.tolist() if (pending.size and available_after == 0) else []
        return self.outbox.make(
            BaSummary, self.t, episode_id=view.episode_id, base=self.id, uavs=len(mine), available=available,
            failed=failed, mean_fuel_ratio=float(view.uf[0, mine, C.FUEL].mean() / view.params[C.P_FUEL_CAP]),
            unserved_hotspots=[int(k) for k in unserved])
