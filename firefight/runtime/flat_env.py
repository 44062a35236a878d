"""Flat MAPPO's view as a PettingZoo ParallelEnv (paper §5.3): ten UAV agents, no CCA or BAs.

Each agent observes 84 floats (the UA's 29 + 10 global hotspot slots x 4 + 5 source slots x 3). The
policy's two heads (macro-action 5, then a second index read as a source slot with goto_water and a
hotspot slot with goto_hotspot) are exposed as one Discrete(13) action, so that the mask is exact
(the second head's meaning depends on the first): 0-4 goto_water source slot s, 5 scoop, 6-10
goto_hotspot hotspot slot h, 11 drop, 12 return (`joint_action`, `split_action`). The observation
is a dict with that `action_mask` (PettingZoo's convention); an infeasible action is refused by the
simulator and counted. Rewards are the UA's (paper §3.5), the task being the current hotspot target.

Three views of the same functions (observe_flat, command, step_rewards, below the env): the
PettingZoo `FlatUavEnv`; `FlatVecEnv`, the trainer's batched path (training/train.py,
`hierarchy: flat_mappo`); and `FlatTorchScriptPolicy`, an exported flat policy folder as a
simulator-level policy (`firefight eval --methods flat_mappo=DIR`).
"""

from __future__ import annotations

import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from command_center_node import cca as CCA
from firefight.levels.config import Levels, check_fits, load_levels, training_seed
from firefight.runtime.vec_env import EpisodeEnd, LevelRows, seed_streams
from sim_node import core as C
from sim_node.metrics import episode_metrics
from sim_node.scenario import Scenario, load_scenario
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
        self.n_actions = caps.flat_actions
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
        return joint_action(self.caps, macro, second)

    def split_action(self, action: int) -> tuple[int, int]:
        """The Discrete action -> (macro, second)."""
        return split_action(self.caps, action)

    def reset(self, seed=None, options=None):
        if seed is None:  # training: seeds >= 10^9 never meet evaluation or validation seeds
            seed = training_seed(self._seeds)
        else:  # this episode is layout `seed`; later unseeded resets follow from it
            seed = int(seed)
            self._seeds = _seed_generator(seed)
        self.seed_ = seed
        self.sim.reset([seed])
        self.agents = list(self.possible_agents)
        obs = self._observe()
        return obs, {a: {} for a in self.agents}

    def _observe(self):
        obs, mask, self.src_slot, self.hot_slot = observe_flat(self.sim, 0, self.caps, self.levels)
        return {agent: {"observation": obs[i], "action_mask": mask[i].astype(np.int8)}
                for i, agent in enumerate(self.possible_agents)}

    def _command(self, i, action):
        return command(self.caps, action, self.src_slot[i], self.hot_slot[i])

    def step(self, actions):
        sim, sc = self.sim, self.scenario
        cmd = sim.idle_commands()
        for i, agent in enumerate(self.possible_agents):
            if agent in actions:
                cmd[0, i] = self._command(i, actions[agent])
        before = StepStart(sim, 0)
        sim.step(cmd)
        r = step_rewards(sim, 0, self.levels.rewards.ua, sc, before)
        rewards = {agent: float(r[i]) for i, agent in enumerate(self.possible_agents)}
        so = sim.so[0]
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


# ---------------------------------------------------------------------- shared by both views
def joint_action(caps, macro: int, second: int) -> int:
    ns, nh = caps.ua_source_head, caps.flat_hotspot_head
    offsets = (0, ns, ns + 1, ns + 1 + nh, ns + 2 + nh)
    return offsets[macro] + (second if macro in (0, 2) else 0)


def split_action(caps, action: int) -> tuple[int, int]:
    a, ns, nh = int(action), caps.ua_source_head, caps.flat_hotspot_head
    if a < ns:
        return 0, a
    if a == ns:
        return 1, 0
    if a < ns + 1 + nh:
        return 2, a - ns - 1
    return (3, 0) if a == ns + 1 + nh else (4, 0)


def observe_flat(sim: C.FireFightSim, b: int, caps, levels):
    """Every UAV's 84 features and Discrete mask in environment b: obs (N, D) float32, mask (N, A)
    bool, and the slot tables that decode an action (source slot -> source, hotspot slot -> hotspot)."""
    sc = sim.scenario
    ns, nh, n = caps.ua_source_head, caps.flat_hotspot_head, sim.n_uav
    tmp = np.zeros((sim.wp.shape[2], 2))
    src_slot = np.zeros((n, caps.flat_sources), np.int64)
    hot_slot = np.zeros((n, caps.flat_hotspots), np.int64)
    obs = np.zeros((n, caps.flat_obs))
    joint = np.zeros((n, caps.flat_actions), np.bool_)
    head_mask = np.zeros(UA.N_MACRO + ns + nh, np.bool_)
    ua_src = np.zeros(caps.ua_sources, np.int64)
    for i in range(n):
        head_mask[:] = False
        ua_src[:] = 0
        UA.flat_features(b, i, sim.params, sim.uf, sim.ui, sim.hf, sim.hi, sim.sf, sim.ei, sim.geo, tmp,
                         sim.n_uav, sim.n_sources, sim.n_hotspots, sc.map.side_km, levels.normalisation.intensity,
                         caps.ua_sources, caps.ua_neighbours, caps.ua_source_head, caps.flat_hotspots,
                         caps.flat_sources, caps.flat_hotspot_head, obs[i], head_mask, ua_src, hot_slot[i],
                         src_slot[i])
        # the heads' masks -> the Discrete action's (the second head's meaning depends on the first)
        joint[i, :ns] = head_mask[UA.N_MACRO:UA.N_MACRO + ns]
        joint[i, ns] = head_mask[1]
        joint[i, ns + 1:ns + 1 + nh] = head_mask[UA.N_MACRO + ns:]
        joint[i, -2], joint[i, -1] = head_mask[3], head_mask[4]
    return obs.astype(np.float32), joint, src_slot, hot_slot


def command(caps, action: int, src_slot: np.ndarray, hot_slot: np.ndarray) -> tuple[int, int]:
    """One UAV's Discrete action -> its simulator command (kind, target)."""
    macro, second = split_action(caps, action)
    kind = UA.MACROS[macro]
    if kind == C.GOTO_WATER:
        return kind, int(src_slot[second]) if second < len(src_slot) else -1
    if kind == C.GOTO_HOTSPOT:
        return kind, int(hot_slot[second]) if second < caps.flat_hotspot_head else -1
    return kind, 0


class StepStart:
    """What a step's UA rewards compare against, read before the step: each UAV's hotspot target
    and its distance (the progress potential), the hotspots' intensity, each UAV's water."""

    def __init__(self, sim: C.FireFightSim, b: int):
        self.distance, self.target = target_distances(sim, b)
        self.intensity = sim.hf[b, :, C.INTENSITY].copy()
        self.water = sim.uf[b, :, C.WATER].copy()


def target_distances(sim: C.FireFightSim, b: int):
    """Distance to the current hotspot target (nan without one): the progress potential."""
    d = np.full(sim.n_uav, np.nan)
    target = np.full(sim.n_uav, -1)
    for i in range(sim.n_uav):
        if sim.ui[b, i, C.TASK] == C.GOTO_HOTSPOT:
            k = target[i] = sim.ui[b, i, C.TARGET]
            d[i] = np.hypot(sim.hf[b, k, C.HX] - sim.uf[b, i, C.UX], sim.hf[b, k, C.HY] - sim.uf[b, i, C.UY])
    return d, target


def step_rewards(sim: C.FireFightSim, b: int, cfg, sc, start: StepStart) -> np.ndarray:
    """(N,) the UA reward of each UAV for the step just taken (paper §3.5), its task being its target."""
    after, targets_after = target_distances(sim, b)
    live = start.intensity.copy()
    so, sof = sim.so[b], sim.sof[b]
    out = np.zeros(sim.n_uav)
    for i in range(sim.n_uav):
        k = so[i, C.SO_DROP_HOT]
        # a drop counts on a hotspot still active when it lands: the simulator applies drops in
        # UAV order, so one put out by an earlier drop of this step is not an effective drop
        on_active = bool(k >= 0 and live[k] > sc.hotspots.safe_intensity)
        if k >= 0:
            live[k] = max(0.0, live[k] - sim.params[C.P_ETA] * start.water[i])
        # potential difference on an unchanged target only (a redirect earns nothing)
        progress = start.distance[i] - after[i] if start.target[i] == targets_after[i] else np.nan
        out[i] = UA.reward(
            cfg, drop_on_task=on_active,
            scooped=bool(so[i, C.SO_SCOOPED]), fuel_kg=float(sof[i, C.SOF_FUEL]),
            airborne=bool(sof[i, C.SOF_DIST] > 0 or not sim.ui[b, i, C.AT_BASE]), dt_s=sc.time.dt_s,
            low_fuel=bool(so[i, C.SO_LOW_FUEL]), nofly_entries=int(so[i, C.SO_NOFLY]),
            progress_km=0.0 if not np.isfinite(progress) else float(progress))
    return out


# ---------------------------------------------------------------------- the batched training path
class FlatVecEnv:
    """Flat MAPPO's B environments in one process, with the interface the trainer drives
    (training/train.py; the same as HierarchyVecEnv's, with one level, "flat"):

        venv = FlatVecEnv(load_scenario("static"), num_envs=16, seed=0)
        venv.reset()
        rows = venv.observe("flat")             # every UAV of every environment
        venv.act("flat", actions)               # (n, 1) Discrete actions; steps every environment
        for end in venv.finished: ...           # episodes that ended (then reset to a training seed)

    Observations, masks, decoding and rewards are FlatUavEnv's own functions (above), so each
    environment plays exactly as the PettingZoo view does for the same seed and actions
    (tests/test_flat_env.py). The shared critic's input is the global state (the CCA's
    observation of the true world, as the hierarchy's critic reads it) plus every UAV's last action
    one-hot (the commands in force); the trainer's critic head adds the agent's id."""

    agent_levels = ("flat",)

    def __init__(self, scenario: Scenario, num_envs: int, levels: Levels | None = None, seed=None,
                 flight_mode: str = "planned"):
        self.scenario = sc = scenario
        self.levels = levels or load_levels()
        self.caps = caps = self.levels.capacities_for(sc.name)
        check_fits(caps, sc)
        B = self.num_envs = int(num_envs)
        self.sim = C.FireFightSim(sc, B, flight_mode)
        self.n_uav = sc.n_uavs
        self.n_agents = {"flat": self.n_uav}
        self.n_actions = caps.flat_actions
        self.critic_size = flat_critic_size(caps)
        self.seed_rngs = seed_streams(seed, B)
        self.seeds = np.zeros(B, np.int64)
        self.last_action = np.full((B, self.n_uav), -1, np.int64)
        self.acc = {"flat": np.zeros((B, self.n_uav))}
        self.last = {"flat": np.full((B, self.n_uav), -1, np.int64)}
        self.rewards = {"flat": np.zeros((B, self.n_uav))}
        self.finished: list[EpisodeEnd] = []

    def reset(self, seeds=None) -> None:
        seeds = [training_seed(self.seed_rngs[b]) for b in range(self.num_envs)] if seeds is None else list(seeds)
        if len(seeds) != self.num_envs:
            raise ValueError(f"reset: {len(seeds)} seeds for {self.num_envs} environments")
        for b, seed in enumerate(seeds):
            self._reset_env(b, int(seed))
        self.finished = []
        self._begin_step()

    def _reset_env(self, b: int, seed: int) -> None:
        self.sim.reset([seed], [b])
        self.seeds[b] = seed
        self.last_action[b] = -1
        self.acc["flat"][b] = 0.0
        self.last["flat"][b] = -1

    def _begin_step(self) -> None:
        self.t = self.sim.ei[:, C.T].copy()
        self.rows = None
        self._critic = None

    def observe(self, level: str = "flat") -> LevelRows:
        if level != "flat":
            raise ValueError(f"{level}: Flat MAPPO has one level, 'flat'")
        B, n = self.num_envs, self.n_uav
        parts = [observe_flat(self.sim, b, self.caps, self.levels) for b in range(B)]
        obs = np.concatenate([p[0] for p in parts])
        mask = np.concatenate([p[1] for p in parts])
        self.src_slot = [p[2] for p in parts]
        self.hot_slot = [p[3] for p in parts]
        env, agent = np.repeat(np.arange(B), n), np.tile(np.arange(n), B)
        last = self.last["flat"][env, agent]
        self.rows = LevelRows("flat", env, agent, obs, mask, ~mask.any(axis=1), self.acc["flat"][env, agent].copy(),
                              np.where(last >= 0, self.t[env] - last, 0), last < 0)
        return self.rows

    def act(self, level: str, actions) -> None:
        rows = self.rows
        if rows is None or level != "flat":
            raise ValueError(f"{level}: observe('flat') before act")
        actions = np.asarray(actions, np.int64).reshape(len(rows.env), -1)[:, 0]
        live = ~rows.null
        r = np.arange(len(actions))
        ok = (actions >= 0) & (actions < self.n_actions)
        ok &= rows.mask[r, np.clip(actions, 0, self.n_actions - 1)]
        bad = np.flatnonzero(live & ~ok)
        if bad.size:
            k = bad[0]
            raise ValueError(f"flat: env {rows.env[k]} agent {rows.agent[k]}: action {int(actions[k])} is masked out")
        sim = self.sim
        cmd = sim.idle_commands()
        for k in np.flatnonzero(live):
            b, i = rows.env[k], rows.agent[k]
            cmd[b, i] = command(self.caps, actions[k], self.src_slot[b][i], self.hot_slot[b][i])
        env, agent = rows.env[live], rows.agent[live]
        self.acc["flat"][env, agent] = 0.0
        self.last["flat"][env, agent] = self.t[env]
        self.last_action[env, agent] = actions[live]
        stepped = np.flatnonzero(~sim.done)
        starts = {b: StepStart(sim, b) for b in stepped}
        sim.step(cmd)
        self.rewards = {"flat": np.zeros((self.num_envs, self.n_uav))}
        for b in stepped:
            self.rewards["flat"][b] = step_rewards(sim, b, self.levels.rewards.ua, self.scenario, starts[b])
        self.acc["flat"] += self.rewards["flat"]
        self.finished = []
        self.t = sim.ei[:, C.T].copy()
        for b in np.flatnonzero(sim.done):
            b = int(b)
            timed_out = bool(sim.ei[b, C.TIMED_OUT])
            last = self.last["flat"][b]
            self.finished.append(EpisodeEnd(b, int(self.seeds[b]), not timed_out, timed_out,
                                            {"flat": self.acc["flat"][b].copy()},
                                            {"flat": np.where(last >= 0, self.t[b] - last, 0)},
                                            self.critic_input(b), episode_metrics(sim, b)))
            self._reset_env(b, training_seed(self.seed_rngs[b]))
        self._begin_step()

    def critic_input(self, b: int) -> np.ndarray:
        sim = self.sim
        busy = sim.ui[b, :, C.TASK] == C.GOTO_HOTSPOT  # no BA keeps tasks: a UAV flying to a fire is taken
        avail = np.array([((sim.ui[b, m, C.FAILED] == 0) & ~busy[m]).mean()
                          for m in (np.flatnonzero(sim.home == j) for j in range(sim.n_bases))])
        t = int(sim.ei[b, C.T])
        truth = CCA.observe(sim, self.caps, self.levels.normalisation.intensity, avail, t / self.scenario.step_limit,
                            cluster_seed=(int(self.seeds[b]), t), b=b)
        actions = np.zeros((self.caps.uavs, self.n_actions), np.float32)
        for i, a in enumerate(self.last_action[b]):
            if a >= 0:
                actions[i, a] = 1.0
        return np.concatenate([truth.obs, actions.ravel()])

    def critic_inputs(self) -> np.ndarray:
        if self._critic is None:
            self._critic = np.stack([self.critic_input(b) for b in range(self.num_envs)])
        return self._critic


def flat_critic_size(caps) -> int:
    """The flat shared critic's input: the CCA's global observation + every UAV's last-action one-hot."""
    return caps.cca_obs + caps.uavs * caps.flat_actions


class FlatTorchScriptPolicy:
    """An exported Flat MAPPO policy folder (training/configs/flat_mappo.yaml) as a sim-level
    policy, `policy(sim) -> commands (B, N, 2)`, so `firefight eval/sim --method flat_mappo=DIR`
    runs it through `run_episode` like any baseline: every UAV its own loaded module at batch 1 on
    one torch thread, argmax over its mask, its recurrent state carried and reset at an episode's
    first step; a UAV with no feasible action (failed) continues and its state stays."""

    name = "flat_mappo"
    flight_mode = "planned"

    def __init__(self, folder, levels, scenario):
        from firefight.policies import load_policy_folder, use_one_thread
        self.folder = load_policy_folder(folder, levels, scenario.name, required=("flat",))
        use_one_thread()
        self.levels, self.caps = levels, levels.capacities_for(scenario.name)
        self.policies = [self.folder.policy("flat", i) for i in range(scenario.n_uavs)]
        self.states: dict = {}

    def __call__(self, sim: C.FireFightSim) -> np.ndarray:
        cmd = sim.idle_commands()
        for b in range(sim.batch_size):
            if sim.done[b]:
                continue
            if sim.ei[b, C.T] == 0:
                self.states[b] = [p.initial_state(1) for p in self.policies]
            obs, mask, src_slot, hot_slot = observe_flat(sim, b, self.caps, self.levels)
            for i, policy in enumerate(self.policies):
                if not mask[i].any():
                    continue
                logits, self.states[b][i] = policy(obs[i:i + 1], mask[i:i + 1], self.states[b][i])
                cmd[b, i] = command(self.caps, int(np.argmax(logits[0])), src_slot[i], hot_slot[i])
        return cmd
