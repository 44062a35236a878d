"""A UAV agent (one per aircraft): hears the layout, world states and its base's task; decides
every 10 s; publishes its command to the simulator and its status to its base (paper §3.3.1). No
ROS here: the node (node.py) and the in-process bus host this same class."""

from __future__ import annotations

import numpy as np

from firefight_msgs_json import BaTask, EpisodeLayout, UavCommand, UavStatus, WorldState
from firefight.levels.agent import Agent, Turn, ba_decides
from sim_node import core as C
from uav_node import ua as UA


class UavAgent(Agent):
    level = "ua"

    def __init__(self, uav_id, scenario, levels, policy=None, greedy=True, boot_id=1):
        super().__init__(f"uav_{uav_id}", uav_id, scenario, levels, policy, greedy, boot_id)
        self.tmp = np.zeros((self.view.wp.shape[2], 2))

    def reset(self, layout: EpisodeLayout) -> None:
        super().reset(layout)
        self.home = int(self.view.home[self.id])
        self.task = -1                 # the hotspot its base gave it, as last heard
        self.task_drops = 0            # its drop count when that task was given
        self.task_step = -1            # the step of that BaTask
        self.last_action = None
        self.src_slot = np.full(self.caps.ua_sources, -1, np.int64)

    def receive(self, msg) -> None:
        if isinstance(msg, WorldState):
            self.receive_world(msg)
        elif isinstance(msg, BaTask):
            if msg.uav != self.id:
                raise ValueError(f"{msg.SCHEMA}: field `$.uav` is {msg.uav}, this is UAV {self.id}")
            if not -1 <= msg.hotspot < self.view.n_hotspots:
                raise ValueError(f"{msg.SCHEMA}: field `$.hotspot` is {msg.hotspot}, out of range")
            self.task, self.task_drops, self.task_step = msg.hotspot, msg.drops_at_tasking, msg.step

    def observe(self) -> Turn:
        if ba_decides(self.levels.intervals, self.t, self.event, self.event_before) and self.task_step < self.t:
            self.fallback(f"no task from ba_{self.home}; keeping hotspot {self.task} (step {self.task_step})")
        view, caps = self.view, self.caps
        obs = np.zeros(caps.ua_obs)
        mask = np.zeros(caps.ua_heads, np.bool_)
        UA.ua_features(0, self.id, self.task, view.params, view.uf, view.ui, view.hf, view.hi, view.sf, view.ei,
                       view.geo, self.tmp, view.n_uav, view.n_sources, view.n_hotspots,
                       self.scenario.map.side_km, caps.ua_sources, caps.ua_neighbours, obs, mask, self.src_slot)
        self.turn = Turn("ua", self.id, obs.astype(np.float32), mask, not mask[:UA.N_MACRO].any())
        return self.turn

    def check(self, action) -> None:
        turn = self._turn_for_action(action)
        if action is not None:
            macro, src = int(action[0]), int(action[1])
            m = turn.mask
            ok = 0 <= macro < UA.N_MACRO and m[macro] and (
                macro != UA.H_GOTO_WATER or (0 <= src < self.caps.ua_source_head and m[UA.N_MACRO + src]))
            if not ok:
                raise ValueError(f"{self.name}: action (macro {macro}, source slot {src}) is masked out")

    def act(self, action) -> list:
        """Decode (macro, source slot) into the simulator command (None: continue) and publish it,
        with its status for its base."""
        self.check(action)
        macro, src = (-1, 0) if action is None else (int(action[0]), int(action[1]))
        kind, target = UA.decode(macro, src, self.task, self.src_slot)
        self.last_action = action if action is None else (macro, src)
        self.turn = None
        view, i, eid = self.view, self.id, self.view.episode_id
        return [self.outbox.make(UavCommand, self.t, episode_id=eid, uav=i, kind=kind, target=target),
                self.outbox.make(UavStatus, self.t, episode_id=eid, uav=i, base=self.home,
                                 status=int(view.ui[0, i, C.STATUS]), fuel_kg=float(view.uf[0, i, C.FUEL]),
                                 water_kg=float(view.uf[0, i, C.WATER]), hotspot=int(self.task),
                                 drops_at_tasking=int(self.task_drops))]
