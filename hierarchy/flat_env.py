"""Flat MAPPO's view as a PettingZoo ParallelEnv (paper §5.3): ten UAV agents, no CCA or BAs.

Each agent observes 84 floats (the UA's 29 + 10 global hotspot slots x 4 + 5 source slots x 3). The
policy's two heads (macro-action 5, then a second index read as a source slot with goto_water and a
hotspot slot with goto_hotspot) are exposed as one Discrete(13) action, so that the mask is exact
(the second head's meaning depends on the first): 0-4 goto_water source slot s, 5 scoop, 6-10
goto_hotspot hotspot slot h, 11 drop, 12 return (`joint_action`, `split_action`). The observation
is a dict with that `action_mask` (PettingZoo's convention); an infeasible action is refused by the
simulator and counted. Rewards are the UA's (paper §3.5), the task being the current hotspot target.
"""

from __future__ import annotations

import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from hierarchy.config import load_levels, training_seed
from sim_node import core as C
from sim_node.metrics import episode_metrics
from sim_node.scenario import load_scenario
from uav_node import ua as UA


def _seed_generator(seed) -> np.random.Generator:
    """The generator of training layout seeds, from an int, a SeedSequence or None (OS entropy)."""
    if seed is not None and not isinstance(seed, np.random.SeedSequence):
        seed = np.random.SeedSequence(int(seed))
    return np.random.Generator(np.random.PCG64(seed))


class FlatUavEnv(ParallelEnv):
    """Flat MAPPO's ten UAVs on one simulator (see the module docstring for spaces and rewards).

    Seeding (PettingZoo/Gymnasium convention). `reset(seed=S)` plays layout seed S exactly (an
    evaluation instance is `reset(seed=n)`, n in 0..N-1) and reseeds the stream of later unseeded
    resets from S. `reset()` without a seed draws the next layout seed from that stream, uniformly in
    [TRAINING_SEED_BASE, 2^63 - 1), so training never meets an evaluation (0..N-1) or validation
    (10000-10099) seed. The stream starts from the constructor's `seed`: an int or a
    `numpy.random.SeedSequence`; None takes fresh OS entropy, so independent instances differ. For
    parallel workers (vector envs, processes) give each its own child, e.g.
    `[FlatUavEnv(seed=s) for s in np.random.SeedSequence(root).spawn(n)]`: the workers play
    different episodes, and the same root entropy replays the same ones. `self.seed_` is the layout
    seed of the current episode.
    """

    metadata = {"name": "firefight_flat_uav_v0", "render_modes": []}

    def __init__(self, suite: str = "static", scenario=None, levels=None, seed=None):
        self.scenario = scenario or load_scenario(suite)
        self.levels = levels or load_levels()
        self.caps = self.levels.capacities_for(self.scenario.name)
        self.sim = C.FireFightSim(self.scenario, 1)
        self.possible_agents = [f"uav_{i}" for i in range(self.scenario.n_uavs)]
        self.agents: list[str] = []
        caps = self.caps
        self.n_src_head, self.n_hot_head = caps.ua_source_head, caps.flat_hotspot_head
        self.n_actions = self.n_src_head + 1 + self.n_hot_head + 2
        self._seeds = _seed_generator(seed)  # the stream of unseeded resets' layout seeds
        self.seed_: int | None = None

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return spaces.Dict({
            "observation": spaces.Box(-np.inf, np.inf, (self.caps.flat_obs,), np.float32),
            "action_mask": spaces.MultiBinary(self.n_actions),
        })

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return spaces.Discrete(self.n_actions)

    def joint_action(self, macro: int, second: int) -> int:
        """(macro, second) of the two heads -> the Discrete action."""
        offsets = (0, self.n_src_head, self.n_src_head + 1, self.n_src_head + 1 + self.n_hot_head,
                   self.n_src_head + 2 + self.n_hot_head)
        return offsets[macro] + (second if macro in (0, 2) else 0)

    def split_action(self, action: int) -> tuple[int, int]:
        """The Discrete action -> (macro, second)."""
        a, ns, nh = int(action), self.n_src_head, self.n_hot_head
        if a < ns:
            return 0, a
        if a == ns:
            return 1, 0
        if a < ns + 1 + nh:
            return 2, a - ns - 1
        return (3, 0) if a == ns + 1 + nh else (4, 0)

    def reset(self, seed=None, options=None):
        if seed is None:  # training: seeds >= 10^9 never meet evaluation or validation seeds
            seed = training_seed(self._seeds)
        else:  # this episode is layout `seed`; later unseeded resets follow from it
            seed = int(seed)
            self._seeds = _seed_generator(seed)
        self.seed_ = seed
        self.sim.reset([seed])
        self.agents = list(self.possible_agents)
        self._target_dist = np.full(self.scenario.n_uavs, np.nan)
        obs = self._observe()
        return obs, {a: {} for a in self.agents}

    def _observe(self):
        caps, sim, sc = self.caps, self.sim, self.scenario
        tmp = np.zeros((sim.wp.shape[2], 2))
        self.src_slot = np.zeros((sim.n_uav, caps.flat_sources), np.int64)
        self.hot_slot = np.zeros((sim.n_uav, caps.flat_hotspots), np.int64)
        out = {}
        for i, agent in enumerate(self.possible_agents):
            obs = np.zeros(caps.flat_obs)
            mask = np.zeros(UA.N_MACRO + self.n_src_head + self.n_hot_head, np.bool_)
            ua_src = np.zeros(caps.ua_sources, np.int64)
            UA.flat_features(0, i, sim.params, sim.uf, sim.ui, sim.hf, sim.hi, sim.sf, sim.ei, sim.geo, tmp,
                             sim.n_uav, sim.n_sources, sim.n_hotspots, sc.map.side_km,
                             self.levels.normalisation.intensity, caps.ua_sources, caps.ua_neighbours,
                             caps.ua_source_head, caps.flat_hotspots, caps.flat_sources,
                             caps.flat_hotspot_head, obs, mask, ua_src, self.hot_slot[i], self.src_slot[i])
            joint = np.zeros(self.n_actions, np.int8)  # heads' masks -> the Discrete action's mask
            joint[:self.n_src_head] = mask[UA.N_MACRO:UA.N_MACRO + self.n_src_head]
            joint[self.n_src_head] = mask[1]
            joint[self.n_src_head + 1:self.n_src_head + 1 + self.n_hot_head] = mask[UA.N_MACRO + self.n_src_head:]
            joint[-2], joint[-1] = mask[3], mask[4]
            out[agent] = {"observation": obs.astype(np.float32), "action_mask": joint}
        return out

    def _command(self, i, action):
        macro, second = self.split_action(action)
        kind = UA.MACROS[macro]
        if kind == C.GOTO_WATER:
            target = int(self.src_slot[i, second]) if second < self.src_slot.shape[1] else -1
        elif kind == C.GOTO_HOTSPOT:
            target = int(self.hot_slot[i, second]) if second < self.caps.flat_hotspot_head else -1
        else:
            target = 0
        return kind, target

    def step(self, actions):
        sim, sc, cfg = self.sim, self.scenario, self.levels.rewards.ua
        cmd = sim.idle_commands()
        for i, agent in enumerate(self.possible_agents):
            if agent in actions:
                cmd[0, i] = self._command(i, actions[agent])
        before, targets_before = self._target_distances()
        live = sim.hf[0, :, C.INTENSITY].copy()
        load = sim.uf[0, :, C.WATER].copy()
        sim.step(cmd)
        after, targets_after = self._target_distances()
        rewards = {}
        so, sof = sim.so[0], sim.sof[0]
        for i, agent in enumerate(self.possible_agents):
            k = so[i, C.SO_DROP_HOT]
            # a drop counts on a hotspot still active when it lands: the simulator applies drops in
            # UAV order, so one put out by an earlier drop of this step is not an effective drop
            on_active = bool(k >= 0 and live[k] > sc.hotspots.safe_intensity)
            if k >= 0:
                live[k] = max(0.0, live[k] - sim.params[C.P_ETA] * load[i])
            # potential difference on an unchanged target only (a redirect earns nothing)
            progress = before[i] - after[i] if targets_before[i] == targets_after[i] else np.nan
            rewards[agent] = UA.reward(
                cfg, drop_on_task=on_active,
                scooped=bool(so[i, C.SO_SCOOPED]), fuel_kg=float(sof[i, C.SOF_FUEL]),
                airborne=bool(sof[i, C.SOF_DIST] > 0 or not sim.ui[0, i, C.AT_BASE]), dt_s=sc.time.dt_s,
                low_fuel=bool(so[i, C.SO_LOW_FUEL]), nofly_entries=int(so[i, C.SO_NOFLY]),
                progress_km=0.0 if not np.isfinite(progress) else float(progress))
        done = bool(sim.done[0])
        timed_out = bool(sim.ei[0, C.TIMED_OUT])
        obs = self._observe()
        terminations = {a: done and not timed_out for a in self.agents}
        truncations = {a: timed_out for a in self.agents}
        infos = {a: {"refused": C.REFUSAL_NAMES[so[i, C.SO_REFUSED]]} for i, a in enumerate(self.agents)}
        if done:
            for a in infos:
                infos[a]["metrics"] = episode_metrics(sim, 0)
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def _target_distances(self):
        """Distance to the current hotspot target (nan without one): the progress potential."""
        sim = self.sim
        d = np.full(sim.n_uav, np.nan)
        target = np.full(sim.n_uav, -1)
        for i in range(sim.n_uav):
            if sim.ui[0, i, C.TASK] == C.GOTO_HOTSPOT:
                k = target[i] = sim.ui[0, i, C.TARGET]
                d[i] = np.hypot(sim.hf[0, k, C.HX] - sim.uf[0, i, C.UX], sim.hf[0, k, C.HY] - sim.uf[0, i, C.UY])
        return d, target
