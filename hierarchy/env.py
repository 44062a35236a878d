"""The hierarchy as an environment: CCA -> BA -> UA -> simulator within each 10 s step.

    env = HierarchicalEnv(load_scenario("static"))
    env.reset(seed=0)
    while not env.done:
        for level in LEVELS:                       # "cca", "ba", "ua", in this order
            turns = env.observe(level)             # the agents of that level deciding now
            env.act(level, {t.agent: my_policy(t) for t in turns})   # the last act steps the sim
        env.rewards                                # this step's reward per level and agent

Decision rule (paper §3.1, §4.4; SPEC §2): the CCA every `cca_steps`, each BA every `ba_steps`, each
UA every step; on an event (E_t = 1, seen in the world state) the CCA decides at once and the BAs at
the event step and again one step later. Between decisions the last command stays in force. Agents
build observations only from the messages they received (firefight_msgs_json), passed here
in-process exactly as the ROS graph will carry them; `messages` holds every message of the step.

An action is, per level: CCA an int array (K,) of base per hotspot slot (-1 for empty slots); BA a
pair (uav slot, hotspot slot) or None for the null action; UA a pair (macro, source slot) or None.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from base_node import ba as BA
from command_center_node import cca as CCA
from firefight_msgs_json import (BaSummary, BaTask, CcaAssignment, Event, Outbox, UavCommand,
                                 UavStatus)
from hierarchy.config import Levels, check_fits, load_levels
from sim_node import core as C
from sim_node.scenario import Scenario
from sim_node.view import WorldView, layout_message, world_message
from uav_node import ua as UA

LEVELS = ("cca", "ba", "ua")


@dataclass
class Turn:
    """One agent's decision point: what it sees and what it may choose."""
    level: str
    agent: int
    obs: np.ndarray
    mask: np.ndarray     # bool, over the level's concatenated heads
    null: bool           # nothing is feasible: the null action is taken without sampling


@dataclass
class StepLog:
    step: int
    decided: dict = field(default_factory=dict)     # level -> agents that decided
    actions: dict = field(default_factory=dict)     # level -> {agent: action}
    messages: list = field(default_factory=list)    # every message object of this step, in order
    commands: np.ndarray | None = None


class HierarchicalEnv:
    def __init__(self, scenario: Scenario, levels: Levels | None = None):
        self.scenario = scenario
        self.levels = levels or load_levels()
        self.caps = self.levels.capacities_for(scenario.name)
        check_fits(self.caps, scenario)
        self.sim = C.FireFightSim(scenario, 1)
        self.view = WorldView(scenario)  # in-process every agent receives the same world state
        sc = scenario
        self.n_bases, self.n_uav, self.n_hot = sc.n_bases, sc.n_uavs, sc.n_hotspots_total
        self.boot_id = 1
        self.outbox = {name: Outbox(name, self.boot_id) for name in
                       ["sim", "cca"] + [f"ba_{j}" for j in range(self.n_bases)]
                       + [f"uav_{i}" for i in range(self.n_uav)]}
        self.done = True

    # ------------------------------------------------------------------ episode
    def reset(self, seed: int) -> None:
        self.sim.reset([seed])
        self.seed = seed
        self.assigned = np.full(self.n_hot, -1, np.int64)   # the CCA's command in force
        self.cca_slots: CCA.CcaObservation | None = None
        self.tasks = np.full(self.n_uav, -1, np.int64)      # each BA's tasks, by UAV
        self.task_drops = np.zeros(self.n_uav, np.int64)    # the UAV's drop count when tasked
        self.base_avail = np.ones(self.n_bases)              # from the latest BA summaries
        self.unserved: dict[int, list] = {}
        self.last_event_step = -10
        self.prev_event = False
        self.commands = self.sim.idle_commands()
        self.last_actions = {"cca": np.full(self.caps.hotspots, -1), "ba": {}, "ua": {}}
        self.rewards = {"cca": 0.0, "ba": np.zeros(self.n_bases), "ua": np.zeros(self.n_uav)}
        self.done = False
        self.turns: dict = {}
        self.layout_msg = layout_message(self.sim, 0, self.outbox["sim"])
        self.view.load(self.layout_msg)
        self._begin_step()

    def _begin_step(self) -> None:
        t = int(self.sim.ei[0, C.T])
        self.log = StepLog(t)
        if t == 0:
            self.log.messages.append(self.layout_msg)
        world = world_message(self.sim, 0, self.outbox["sim"])
        self.log.messages.append(world)
        self.view.update(world)
        self.event = bool(world.events)
        if self.event:
            self.log.messages.append(self.outbox["sim"].make(Event, t, episode_id=world.episode_id,
                                                             causes=list(world.events)))
        iv = self.levels.intervals
        self.deciding = {
            "cca": t % iv.cca_steps == 0 or self.event,
            # BAs: regular rhythm, the event step, and one step after it
            "ba": t % iv.ba_steps == 0 or self.event or self.prev_event,
            "ua": True,
        }
        self.prev_event = self.event
        self.step_index = t
        self._pre = self._snapshot()

    @property
    def t(self) -> int:
        return self.step_index

    def _cluster_seed(self) -> tuple[int, int]:
        """k-means seed of this episode and step (the same in every process)."""
        return (self.seed, self.t)

    # ------------------------------------------------------------------ observe / act
    def observe(self, level: str) -> list[Turn]:
        if not self.deciding[level]:
            self.turns[level] = {}
            return []
        turns = getattr(self, f"_observe_{level}")()
        self.turns[level] = {t.agent: t for t in turns}
        return turns

    def act(self, level: str, actions: dict) -> None:
        """Apply the level's choices; every action must be allowed by its turn's mask."""
        if self.deciding[level]:
            for agent, action in actions.items():
                self._check(level, agent, action)
            self.log.decided[level] = sorted(actions)
            self.log.actions[level] = actions
        getattr(self, f"_act_{level}")(actions if self.deciding[level] else {})

    def _check(self, level: str, agent: int, action) -> None:
        turn = self.turns.get(level, {}).get(agent)
        if turn is None:
            raise ValueError(f"{level}_{agent}: not deciding at step {self.t}")
        m = turn.mask
        if action is None:
            if not turn.null:
                raise ValueError(f"{level}_{agent}: the null action is only for turns with nothing feasible")
            return
        if turn.null:
            raise ValueError(f"{level}_{agent}: nothing is feasible, the action must be None")
        if level == "cca":
            a = np.asarray(action)
            K, M = self.caps.hotspots, self.caps.bases
            heads = m.reshape(K, M)
            for s in range(K):
                ok = (a[s] == -1) if not heads[s].any() else (0 <= a[s] < M and heads[s, a[s]])
                if not ok:
                    raise ValueError(f"cca: slot {s} -> base {a[s]} is masked out")
        elif level == "ba":
            u, h = action
            n = self.caps.ba_uavs
            if not (0 <= u < n and m[u] and 0 <= h < self.caps.ba_hotspots and m[n + h]):
                raise ValueError(f"ba_{agent}: action (uav slot {u}, hotspot slot {h}) is masked out")
        else:
            macro, src = action
            ok = 0 <= macro < UA.N_MACRO and m[macro] and (macro != 0 or (0 <= src < self.caps.ua_source_head
                                                                          and m[UA.N_MACRO + src]))
            if not ok:
                raise ValueError(f"ua_{agent}: action (macro {macro}, source slot {src}) is masked out")

    # CCA ---------------------------------------------------------------
    def _observe_cca(self) -> list[Turn]:
        sc = self.scenario
        t_frac = self.t / sc.step_limit
        self.cca_slots = CCA.observe(self.view, self.caps, self.levels.normalisation.intensity,
                                     self.base_avail, t_frac, cluster_seed=self._cluster_seed())
        mask = self.cca_slots.mask
        return [Turn("cca", 0, self.cca_slots.obs, mask, not mask.any())]

    def _act_cca(self, actions: dict) -> None:
        if not self.deciding["cca"]:
            return
        if actions.get(0) is not None:
            action = np.asarray(actions[0], np.int64)
            self.last_actions["cca"] = action
            self.assigned = CCA.decode(action, self.cca_slots, self.n_hot)
        active = np.flatnonzero(self.assigned >= 0)  # the complete assignment in force, every time
        self.log.messages.append(self.outbox["cca"].make(
            CcaAssignment, self.t, episode_id=self.view.episode_id,
            hotspot_id=active.tolist(), base=self.assigned[active].tolist()))

    # BA ----------------------------------------------------------------
    def _observe_ba(self) -> list[Turn]:
        caps, sc = self.caps, self.scenario
        view = self.view
        # a task is one sortie: it ends with that UAV's drop (its drop count rose), when the
        # hotspot is out, when the CCA moved the hotspot before the UAV set off, or on a failure
        for i in range(self.n_uav):
            k = self.tasks[i]
            if k < 0:
                continue
            out = view.hi[0, k, C.PRESENT] == 0 or view.hf[0, k, C.INTENSITY] <= sc.hotspots.safe_intensity
            dropped = view.ui[0, i, C.UAV_DROPS] > self.task_drops[i]
            # the CCA gave the hotspot to another base, and this UAV is not yet on its way
            moved = self.assigned[k] != self.sim.home[i] and not (
                view.ui[0, i, C.TASK] == C.GOTO_HOTSPOT and view.ui[0, i, C.TARGET] == k)
            if out or dropped or moved or view.ui[0, i, C.FAILED]:
                self.tasks[i] = -1
        M = self.n_bases
        obs = np.zeros((M, caps.ba_obs))
        mask = np.zeros((M, caps.ba_heads), np.bool_)
        uav_slot = np.zeros((M, caps.ba_uavs), np.int64)
        hot_slot = np.zeros((M, caps.ba_hotspots), np.int64)
        counts = np.zeros((M, 2), np.int64)
        pending = np.zeros((M, caps.ba_hotspots), np.bool_)
        BA.ba_features_all(self.assigned, self.tasks, view.params, view.uf, view.ui, view.hf, view.hi,
                           view.sf, view.geo, M, view.n_uav, view.n_sources, view.n_hotspots,
                           sc.map.side_km, self.levels.normalisation.intensity, self.t / sc.step_limit,
                           caps.ba_hotspots, caps.ba_uavs, caps.ba_sources, obs, mask, uav_slot,
                           hot_slot, pending, counts)
        self.ba_slots = {j: (uav_slot[j], hot_slot[j], counts[j, 0], counts[j, 1],
                             hot_slot[j][pending[j]]) for j in range(M)}
        obs = obs.astype(np.float32)
        null = (~mask.any(axis=1)).tolist()
        return [Turn("ba", j, obs[j], mask[j], null[j]) for j in range(M)]

    def _act_ba(self, actions: dict) -> None:
        if not self.deciding["ba"]:
            return
        for j in range(self.n_bases):
            uav_slot, hot_slot, n_avail, n_pending, pending = self.ba_slots[j]
            a = actions.get(j)
            if a is not None:
                u, h = int(a[0]), int(a[1])
                self.tasks[uav_slot[u]] = hot_slot[h]
                self.task_drops[uav_slot[u]] = self.view.ui[0, uav_slot[u], C.UAV_DROPS]
                self.last_actions["ba"][j] = (u, h)
            else:
                self.last_actions["ba"][j] = None
            for i in np.flatnonzero(self.sim.home == j):  # the complete command in force, to each UAV
                self.log.messages.append(self.outbox[f"ba_{j}"].make(
                    BaTask, self.t, episode_id=self.view.episode_id, base=j, uav=int(i),
                    hotspot=int(self.tasks[i])))
            if a is not None:
                pending = pending[pending != hot_slot[int(a[1])]]
            unserved = pending.size > 0 and (n_avail - (1 if a is not None else 0)) == 0
            if self.t % self.levels.intervals.summary_steps == 0 or unserved:
                self._summary(j, pending if unserved else pending[:0])

    def _summary(self, j: int, unserved: np.ndarray) -> None:
        view = self.view
        mine = np.flatnonzero(self.sim.home == j)
        failed = int(view.ui[0, mine, C.FAILED].sum())
        available = int(((view.ui[0, mine, C.FAILED] == 0) & (self.tasks[mine] < 0)).sum())
        waiting = [int(k) for k in unserved]
        self.base_avail[j] = available / max(1, len(mine))
        self.log.messages.append(self.outbox[f"ba_{j}"].make(
            BaSummary, self.t, episode_id=view.episode_id, base=j, uavs=len(mine), available=available,
            failed=failed, mean_fuel_ratio=float(view.uf[0, mine, C.FUEL].mean() / view.params[C.P_FUEL_CAP]),
            unserved_hotspots=waiting))

    # UA ----------------------------------------------------------------
    def _observe_ua(self) -> list[Turn]:
        caps, sc, view = self.caps, self.scenario, self.view
        n = self.n_uav
        obs = np.zeros((n, caps.ua_obs))
        mask = np.zeros((n, caps.ua_heads), np.bool_)
        self.src_slot = np.zeros((n, caps.ua_sources), np.int64)
        UA.ua_features_all(self.tasks, view.params, view.uf, view.ui, view.hf, view.hi, view.sf,
                           view.ei, view.geo, n, view.n_sources, view.n_hotspots, sc.map.side_km,
                           caps.ua_sources, caps.ua_neighbours, obs, mask,
                           self.src_slot)
        obs = obs.astype(np.float32)
        null = (~mask[:, :UA.N_MACRO].any(axis=1)).tolist()  # one call, not one per UAV
        return [Turn("ua", i, obs[i], mask[i], null[i]) for i in range(n)]

    def _act_ua(self, actions: dict) -> None:
        cmd = self.sim.idle_commands()
        for i in range(self.n_uav):
            a = actions.get(i)
            macro, src = (-1, 0) if a is None else (int(a[0]), int(a[1]))
            kind, target = UA.decode(macro, src, int(self.tasks[i]), self.src_slot[i])
            cmd[0, i] = (kind, target)
            self.last_actions["ua"][i] = None if a is None else (macro, src)
            self.log.messages.append(self.outbox[f"uav_{i}"].make(
                UavCommand, self.t, episode_id=self.view.episode_id, uav=i, kind=kind, target=target))
            self.log.messages.append(self.outbox[f"uav_{i}"].make(
                UavStatus, self.t, episode_id=self.view.episode_id, uav=i, base=int(self.sim.home[i]),
                status=int(self.view.ui[0, i, C.STATUS]), fuel_kg=float(self.view.uf[0, i, C.FUEL]),
                water_kg=float(self.view.uf[0, i, C.WATER]), hotspot=int(self.tasks[i])))
        self.log.commands = cmd
        self.sim.step(cmd)
        self._rewards()
        self.done = bool(self.sim.done[0])
        self.finished_log = self.log
        if not self.done:
            self._begin_step()

    # ------------------------------------------------------------------ rewards
    def _snapshot(self):
        sim = self.sim
        intensity = np.where(sim.hi[0, :, C.PRESENT] != 0, sim.hf[0, :, C.INTENSITY], 0.0)
        return intensity, self._task_distance(), self.tasks.copy()

    def _task_distance(self) -> np.ndarray:
        sim = self.sim
        d = np.full(self.n_uav, np.nan)
        for i in range(self.n_uav):
            k = self.tasks[i]
            if k >= 0:
                d[i] = np.hypot(sim.hf[0, k, C.HX] - sim.uf[0, i, C.UX], sim.hf[0, k, C.HY] - sim.uf[0, i, C.UY])
        return d

    def _rewards(self) -> None:
        sim, cfg, sc = self.sim, self.levels.rewards, self.scenario
        before, dist_before, tasks_before = self._pre
        after = np.where(sim.hi[0, :, C.PRESENT] != 0, sim.hf[0, :, C.INTENSITY], 0.0)
        i_norm = self.levels.normalisation.intensity
        r_cca = CCA.reward(cfg.cca, float(after.sum()), float(sim.ef[0, C.INIT_I]), sc.time.dt_s,
                           CCA.imbalance(sim, self.assigned, i_norm))
        r_ba = np.zeros(self.n_bases)
        # drop in intensity on each base's hotspots (spread counts against it); arrivals excluded
        drop = np.where(before > 0, before - after, 0.0)
        for j in range(self.n_bases):
            mine = np.flatnonzero(self.sim.home == j)
            fire_on = after.max() > sc.hotspots.safe_intensity
            idle = int((sim.ui[0, mine, C.STATUS] == C.ST_STANDBY).sum()) if fire_on else 0
            r_ba[j] = BA.reward(cfg.ba, r_cca, float(drop[self.assigned == j].sum()), idle)
        dist_after = self._task_distance()
        r_ua = np.zeros(self.n_uav)
        so, sof = sim.so[0], sim.sof[0]
        for i in range(self.n_uav):
            k = self.tasks[i]
            # potential-based: only the distance closed on an unchanged task (a new task, none, or
            # a switch earns nothing, so flying away and back nets zero)
            progress = dist_before[i] - dist_after[i] if tasks_before[i] == k else np.nan
            progress = 0.0 if not np.isfinite(progress) else float(progress)
            dropped = so[i, C.SO_DROP_HOT]
            r_ua[i] = UA.reward(cfg.ua, drop_on_task=bool(dropped >= 0 and dropped == k and before[k] > sc.hotspots.safe_intensity),
                                scooped=bool(so[i, C.SO_SCOOPED]), fuel_kg=float(sof[i, C.SOF_FUEL]),
                                airborne=not sim.ui[0, i, C.AT_BASE] or sof[i, C.SOF_DIST] > 0,
                                dt_s=sc.time.dt_s, low_fuel=bool(so[i, C.SO_LOW_FUEL]),
                                nofly_entries=int(so[i, C.SO_NOFLY]), progress_km=progress)
        self.rewards = {"cca": r_cca, "ba": r_ba, "ua": r_ua}

    # ------------------------------------------------------------------ critic input
    def critic_input(self) -> np.ndarray:
        """Global state (the CCA observation of the true world) + the commands in force: per hotspot
        slot a base one-hot, per BA its last (UAV, hotspot) one-hots, per UA its last (macro,
        source) one-hots (SPEC §2: the previous decisions, not the action being valued)."""
        caps = self.caps
        sc = self.scenario
        truth = CCA.observe(self.sim, caps, self.levels.normalisation.intensity, self._true_avail(),
                            self.t / sc.step_limit, cluster_seed=self._cluster_seed())
        out = [truth.obs]
        cca = np.zeros((caps.hotspots, caps.bases), np.float32)
        for s, m in enumerate(self.last_actions["cca"]):
            if m >= 0:
                cca[s, m] = 1.0
        out.append(cca.reshape(-1))
        for j in range(caps.bases):
            v = np.zeros(caps.ba_heads, np.float32)
            a = self.last_actions["ba"].get(j)
            if a is not None:
                v[a[0]] = 1.0
                v[caps.ba_uavs + a[1]] = 1.0
            out.append(v)
        for i in range(caps.uavs):
            v = np.zeros(caps.ua_heads, np.float32)
            a = self.last_actions["ua"].get(i)
            if a is not None:
                v[a[0]] = 1.0
                if a[0] == 0:
                    v[UA.N_MACRO + a[1]] = 1.0
            out.append(v)
        return np.concatenate(out)

    def _true_avail(self) -> np.ndarray:
        avail = np.zeros(self.n_bases)
        for j in range(self.n_bases):
            mine = np.flatnonzero(self.sim.home == j)
            avail[j] = ((self.sim.ui[0, mine, C.FAILED] == 0) & (self.tasks[mine] < 0)).mean()
        return avail
