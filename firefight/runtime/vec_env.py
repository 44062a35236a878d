"""The hierarchy's vector-environment API: B environments in one process, one call per level.

    venv = HierarchyVecEnv(load_scenario("static"), num_envs=16, seed=0)
    venv.reset()
    while training:
        for level in LEVELS:                        # "cca", "ba", "ua"
            rows = venv.observe(level)              # every agent of that level deciding now, all envs
            venv.act(level, policy(rows.obs, rows.mask))   # one action row per observed row
        for end in venv.finished:                   # episodes that ended in that step (then reset)
            ...

This is the training path. It applies the agents' own rules (firefight/levels/agent.py and the three
level folders: task bookkeeping, decoding, summaries) with the same compiled builders, straight on
the simulator's batched arrays, so its observations and masks equal, bit for bit, what the agent
classes build from their messages for the same state (tests/test_vec_env.py). Without link cuts the
agents' views hold exactly the present simulator state, which is what this path reads.

Rows (`LevelRows`): `env`, `agent`, `obs`, `mask`, `null` (nothing feasible: act ignores the row)
and, for each row, `reward` = that agent's level reward summed over the steps since its previous
non-null decision in this episode, and `elapsed` = those steps (discount gamma ** elapsed); `first`
marks an agent's first non-null decision of the episode: no earlier decision of its own ends there,
so its `reward` (what accrued before it) belongs to none. Null rows leave the sums running: a
failed UAV under repair or a BA with nothing to assign is no training sample.

Action rows, per level: CCA int (n, K) base per hotspot slot (-1 where the slot is empty); BA int
(n, 2) (uav slot, hotspot slot); UA int (n, 2) (macro, source slot). Every non-null row must be
allowed by its mask.

An episode that ends in a step is reported in `finished` (its `terminated`/`truncated` flags, each
agent's reward sum and elapsed steps since its last decision, the critic input of the final state
for bootstrapping a truncation, and the metrics), and its environment is reset at once to the next
training layout seed (>= 10^9, drawn from the environment's SeedSequence), so `observe` always
sees live episodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from base_node import ba as BA
from command_center_node import cca as CCA
from firefight.levels.agent import ba_decides, cca_decides
from firefight.runtime.centralised import RewardModel, critic_input
from firefight.levels.config import TRAINING_SEED_BASE, Levels, check_fits, load_levels, training_seed
from sim_node import core as C
from sim_node.metrics import episode_metrics
from sim_node.scenario import Scenario
from uav_node import ua as UA

LEVELS = ("cca", "ba", "ua")
MACRO_KIND = np.array(UA.MACROS, np.int64)


def seed_streams(seed, n: int) -> list:
    """One generator of training layout seeds per environment, spawned from `seed` (an int, a
    SeedSequence or None; or a list of one SeedSequence per environment, a training worker's share
    of its run's): the same root replays the same episodes."""
    if isinstance(seed, list):
        if len(seed) != n:
            raise ValueError(f"seed_streams: {len(seed)} seed sequences for {n} environments")
        return [np.random.default_rng(s) for s in seed]
    root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return [np.random.default_rng(s) for s in root.spawn(n)]


@dataclass
class LevelRows:
    level: str
    env: np.ndarray       # (n,) environment index
    agent: np.ndarray     # (n,) agent index within its level
    obs: np.ndarray       # (n, D) float32
    mask: np.ndarray      # (n, A) bool
    null: np.ndarray      # (n,) bool
    reward: np.ndarray    # (n,) level reward since the agent's previous non-null decision
    elapsed: np.ndarray   # (n,) steps since then
    first: np.ndarray     # (n,) bool: no previous decision in this episode


@dataclass
class EpisodeEnd:
    env: int
    seed: int
    terminated: bool      # every hotspot out
    truncated: bool       # the step limit
    reward: dict          # level -> (n_agents,) reward since each agent's last decision
    elapsed: dict         # level -> (n_agents,) steps since then
    critic: np.ndarray    # critic input of the final state
    metrics: dict


class HierarchyVecEnv:
    agent_levels = LEVELS  # the levels the trainer drives, in decision order

    def __init__(self, scenario: Scenario, num_envs: int, levels: Levels | None = None, seed=None,
                 flight_mode: str = "planned"):
        self.scenario = sc = scenario
        self.levels = levels or load_levels()
        self.caps = caps = self.levels.capacities_for(sc.name)
        check_fits(caps, sc)
        B = self.num_envs = int(num_envs)
        self.sim = C.FireFightSim(sc, B, flight_mode)
        self.reward_model = RewardModel(self.levels, sc)
        self.n_bases, self.n_uav, self.n_hot = sc.n_bases, sc.n_uavs, sc.n_hotspots_total
        self.n_agents = {"cca": 1, "ba": self.n_bases, "ua": self.n_uav}
        self.seed_rngs = seed_streams(seed, B)
        self.seeds = np.zeros(B, np.int64)
        # the agents' records, per environment
        self.assigned = np.full((B, self.n_hot), -1, np.int64)
        self.tasks = np.full((B, self.n_uav), -1, np.int64)
        self.task_drops = np.zeros((B, self.n_uav), np.int64)
        self.base_avail = np.ones((B, self.n_bases))
        self.cca_last = np.full((B, caps.hotspots), -1, np.int64)
        self.ba_last = np.full((B, self.n_bases, 2), -1, np.int64)
        self.ua_last = np.full((B, self.n_uav, 2), -1, np.int64)
        self.cca_slots: list = [None] * B
        self.event = np.zeros(B, bool)
        self.event_before = np.zeros(B, bool)
        # reward sums since each agent's last non-null decision
        self.acc = {lv: np.zeros((B, n)) for lv, n in self.n_agents.items()}
        self.last = {lv: np.full((B, n), -1, np.int64) for lv, n in self.n_agents.items()}
        self.rows: dict = {}
        self.finished: list[EpisodeEnd] = []

    # ------------------------------------------------------------------ episodes
    def reset(self, seeds=None) -> None:
        """Reset every environment: to the given layout seeds, or to fresh training seeds."""
        seeds = [self._next_seed(b) for b in range(self.num_envs)] if seeds is None else list(seeds)
        if len(seeds) != self.num_envs:
            raise ValueError(f"reset: {len(seeds)} seeds for {self.num_envs} environments")
        for b, seed in enumerate(seeds):
            self._reset_env(b, int(seed))
        self.finished = []
        self._begin_step()

    def _next_seed(self, b: int) -> int:
        return training_seed(self.seed_rngs[b])

    def _reset_env(self, b: int, seed: int) -> None:
        self.sim.reset([seed], [b])
        self.seeds[b] = seed
        self.assigned[b] = -1
        self.tasks[b] = -1
        self.task_drops[b] = 0
        self.base_avail[b] = 1.0
        self.cca_last[b] = -1
        self.ba_last[b] = -1
        self.ua_last[b] = -1
        self.cca_slots[b] = None
        self.event[b] = self.event_before[b] = False
        for lv in LEVELS:
            self.acc[lv][b] = 0.0
            self.last[lv][b] = -1

    def _begin_step(self) -> None:
        sim = self.sim
        self.t = sim.ei[:, C.T].copy()
        self.event_before = np.where(self.t == 0, False, self.event)
        self.event = sim.ei[:, C.EVENT_NOW] != 0
        self.event[self.t == 0] = False
        self.rows = {}
        self._start = [self.reward_model.start(sim, b, self.tasks[b]) for b in range(self.num_envs)]
        self._critic = None

    # ------------------------------------------------------------------ observe
    def deciding(self, level: str) -> np.ndarray:
        """(B,) which environments' agents of this level decide now."""
        iv = self.levels.intervals
        if level == "cca":
            return np.array([cca_decides(iv, int(t), bool(e)) for t, e in zip(self.t, self.event)])
        if level == "ba":
            return np.array([ba_decides(iv, int(t), bool(e), bool(p))
                             for t, e, p in zip(self.t, self.event, self.event_before)])
        return np.ones(self.num_envs, bool)

    def observe(self, level: str) -> LevelRows:
        envs = np.flatnonzero(self.deciding(level))
        obs, mask, null = getattr(self, f"_observe_{level}")(envs)
        n = self.n_agents[level]
        env = np.repeat(envs, n)
        agent = np.tile(np.arange(n), len(envs))
        t = self.t[env]
        last = self.last[level][env, agent]
        rows = LevelRows(level, env, agent, obs, mask, null, self.acc[level][env, agent].copy(),
                         np.where(last >= 0, t - last, 0), last < 0)
        self.rows[level] = rows
        return rows

    def _t_frac(self) -> np.ndarray:
        return self.t / self.scenario.step_limit

    def _observe_cca(self, envs):
        caps, sim = self.caps, self.sim
        obs = np.zeros((len(envs), caps.cca_obs), np.float32)
        mask = np.zeros((len(envs), caps.cca_heads), bool)
        i_norm = self.levels.normalisation.intensity
        for r, b in enumerate(envs):
            slots = CCA.observe(sim, caps, i_norm, self.base_avail[b], float(self._t_frac()[b]),
                                cluster_seed=(int(self.seeds[b]), int(self.t[b])), b=int(b))
            self.cca_slots[b] = slots
            obs[r], mask[r] = slots.obs, slots.mask
        return obs, mask, ~mask.any(axis=1)

    def _observe_ba(self, envs):
        caps, sim, sc = self.caps, self.sim, self.scenario
        prm = sim.params
        for b in envs:
            for j in range(self.n_bases):
                BA.end_tasks(b, j, self.assigned[b], self.tasks[b], self.task_drops[b], prm, sim.ui, sim.hf,
                             sim.hi, self.n_uav)
        n = len(envs) * self.n_bases
        env = np.repeat(envs, self.n_bases).astype(np.int64)
        base = np.tile(np.arange(self.n_bases), len(envs)).astype(np.int64)
        obs = np.zeros((n, caps.ba_obs))
        mask = np.zeros((n, caps.ba_heads), np.bool_)
        self.uav_slot = np.zeros((n, caps.ba_uavs), np.int64)
        self.hot_slot = np.zeros((n, caps.ba_hotspots), np.int64)
        self.pending = np.zeros((n, caps.ba_hotspots), np.bool_)
        self.ba_counts = np.zeros((n, 2), np.int64)
        BA.ba_features_rows(env, base, self.assigned, self.tasks, prm, sim.uf, sim.ui, sim.hf, sim.hi, sim.sf,
                            sim.sites, self.n_uav, sim.n_sources, self.n_hot, sc.map.side_km,
                            self.levels.normalisation.intensity, self._t_frac(), caps.ba_hotspots, caps.ba_uavs,
                            caps.ba_sources, obs, mask, self.uav_slot, self.hot_slot, self.pending, self.ba_counts)
        return obs.astype(np.float32), mask, ~mask.any(axis=1)

    def _observe_ua(self, envs):
        caps, sim, sc = self.caps, self.sim, self.scenario
        n = len(envs) * self.n_uav
        env = np.repeat(envs, self.n_uav).astype(np.int64)
        uav = np.tile(np.arange(self.n_uav), len(envs)).astype(np.int64)
        obs = np.zeros((n, caps.ua_obs))
        mask = np.zeros((n, caps.ua_heads), np.bool_)
        self.src_slot = np.zeros((n, caps.ua_sources), np.int64)
        UA.ua_features_rows(env, uav, self.tasks, sim.params, sim.uf, sim.ui, sim.hf, sim.hi, sim.sf, sim.ei,
                            sim.geo, self.n_uav, sim.n_sources, self.n_hot, sc.map.side_km, caps.ua_sources,
                            caps.ua_neighbours, obs, mask, self.src_slot)
        return obs.astype(np.float32), mask, ~mask[:, :UA.N_MACRO].any(axis=1)

    # ------------------------------------------------------------------ act
    def act(self, level: str, actions) -> None:
        """Apply one action row per observed row (null rows are ignored). The UA level's act
        steps every environment."""
        rows = self.rows.get(level)
        if rows is None:
            raise ValueError(f"{level}: observe before act")
        actions = np.asarray(actions, np.int64)
        want = (len(rows.env), self.caps.hotspots if level == "cca" else 2)
        if actions.shape != want:
            raise ValueError(f"{level}: actions of shape {actions.shape}, expected {want}")
        live = ~rows.null
        bad = np.flatnonzero(live & ~self._allowed(level, rows.mask, actions))
        if bad.size:
            r = bad[0]
            raise ValueError(f"{level}: env {rows.env[r]} agent {rows.agent[r]}: action {actions[r].tolist()} is masked out")
        env, agent = rows.env[live], rows.agent[live]
        self.acc[level][env, agent] = 0.0
        self.last[level][env, agent] = self.t[env]
        getattr(self, f"_act_{level}")(rows, actions)
        if level == "ua":
            self._step()

    def _allowed(self, level, mask, a) -> np.ndarray:
        r = np.arange(len(a))
        if level == "cca":
            K, M = self.caps.hotspots, self.caps.bases
            heads = mask.reshape(len(a), K, M)
            has = heads.any(axis=2)
            inside = (a >= 0) & (a < M)
            pick = np.take_along_axis(heads, np.clip(a, 0, M - 1)[:, :, None], axis=2)[:, :, 0]
            return np.where(has, inside & pick, a == -1).all(axis=1)
        if level == "ba":
            n, k = self.caps.ba_uavs, self.caps.ba_hotspots
            u, h = a[:, 0], a[:, 1]
            ok = (u >= 0) & (u < n) & (h >= 0) & (h < k)
            return ok & mask[r, np.clip(u, 0, n - 1)] & mask[r, n + np.clip(h, 0, k - 1)]
        macro, src = a[:, 0], a[:, 1]
        ok = (macro >= 0) & (macro < UA.N_MACRO)
        ok &= mask[r, np.clip(macro, 0, UA.N_MACRO - 1)]
        need_src = macro == UA.H_GOTO_WATER
        src_ok = (src >= 0) & (src < self.caps.ua_source_head)
        src_ok &= mask[r, UA.N_MACRO + np.clip(src, 0, self.caps.ua_source_head - 1)]
        return ok & (~need_src | src_ok)

    def _act_cca(self, rows, actions):
        for r in np.flatnonzero(~rows.null):
            b = rows.env[r]
            self.cca_last[b] = actions[r]
            self.assigned[b] = CCA.decode(actions[r], self.cca_slots[b], self.n_hot)

    def _act_ba(self, rows, actions):
        ui, home = self.sim.ui, self.sim.home
        for r in range(len(rows.env)):
            b, j = rows.env[r], rows.agent[r]
            if rows.null[r]:
                self.ba_last[b, j] = -1
            else:
                u, h = actions[r]
                i = self.uav_slot[r, u]
                self.tasks[b, i] = self.hot_slot[r, h]
                self.task_drops[b, i] = ui[b, i, C.UAV_DROPS]
                self.ba_last[b, j] = (u, h)
            # what the CCA reads from this base's summary (base_node/agent.py): its available share
            mine = home == j
            available = int(((ui[b, mine, C.FAILED] == 0) & (self.tasks[b, mine] < 0)).sum())
            self.base_avail[b, j] = available / max(1, int(mine.sum()))

    def _act_ua(self, rows, actions):
        cmd = self.sim.idle_commands()
        live = ~rows.null
        macro = np.where(live, actions[:, 0], -1)
        src = np.where(live & (macro == UA.H_GOTO_WATER), actions[:, 1], 0)
        kind = np.where(live, MACRO_KIND[np.clip(macro, 0, UA.N_MACRO - 1)], C.CONTINUE)
        source = self.src_slot[np.arange(len(macro)), src]
        task = self.tasks[rows.env, rows.agent]
        target = np.where(kind == C.GOTO_WATER, source, np.where(kind == C.GOTO_HOTSPOT, task, 0))
        cmd[rows.env, rows.agent, 0] = kind
        cmd[rows.env, rows.agent, 1] = target
        self.ua_last[rows.env, rows.agent, 0] = macro
        self.ua_last[rows.env, rows.agent, 1] = np.where(live, src, -1)
        self.commands = cmd

    def _step(self) -> None:
        sim = self.sim
        stepped = np.flatnonzero(~sim.done)
        sim.step(self.commands)
        self.rewards = {lv: np.zeros((self.num_envs, n)) for lv, n in self.n_agents.items()}
        for b in stepped:
            r_cca, r_ba, r_ua = self.reward_model.step(sim, b, self._start[b], self.assigned[b], self.tasks[b])
            self.rewards["cca"][b], self.rewards["ba"][b], self.rewards["ua"][b] = r_cca, r_ba, r_ua
        for lv in LEVELS:
            self.acc[lv] += self.rewards[lv]
        self.finished = []
        self.t = sim.ei[:, C.T].copy()
        for b in np.flatnonzero(sim.done):
            timed_out = bool(sim.ei[b, C.TIMED_OUT])
            self.finished.append(EpisodeEnd(
                int(b), int(self.seeds[b]), not timed_out, timed_out,
                {lv: self.acc[lv][b].copy() for lv in LEVELS},
                {lv: np.where(self.last[lv][b] >= 0, self.t[b] - self.last[lv][b], 0) for lv in LEVELS},
                self.critic_input(int(b)), episode_metrics(sim, int(b))))
            self._reset_env(int(b), self._next_seed(int(b)))
        self._begin_step()

    # ------------------------------------------------------------------ critic
    @property
    def critic_size(self) -> int:
        return self.caps.critic

    def critic_input(self, b: int) -> np.ndarray:
        """Environment b's critic input now (firefight/runtime/centralised.py)."""
        ba = [None if a[0] < 0 else tuple(a) for a in self.ba_last[b]]
        ua = [None if a[0] < 0 else tuple(a) for a in self.ua_last[b]]
        return critic_input(self.levels, self.caps, self.sim, b, int(self.seeds[b]), self.tasks[b],
                            self.cca_last[b], ba, ua)

    def critic_inputs(self) -> np.ndarray:
        """(B, C) every environment's critic input at this step, computed once per step."""
        if self._critic is None:
            self._critic = np.stack([self.critic_input(b) for b in range(self.num_envs)])
        return self._critic
