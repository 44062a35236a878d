"""Playing the levels' policies in batched environments: the one rollout loop (`play_step`) that
collection, validation, the export check and the diagnosis all run.

    players = Players(models, venv.num_envs, venv.n_agents, greedy=True)
    for _ in range(steps):
        for end in play_step(venv, players):   # every level decides, the simulator steps
            ...                                 # episodes that ended (their environments reset)

`Collector` is training's rollout (step 1 of training/train.py's docstring): the behaviour actors
play and every decision becomes one transition of its agent's track; `validate` plays the current
actors on the validation seeds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from firefight.policies import ScriptedPolicy
from firefight.runtime.flat_env import FlatVecEnv
from firefight.runtime.vec_env import HierarchyVecEnv
from firefight.training.config import TrainConfig
from firefight.training.models import LevelModels
from firefight.training.team import SOLO, Team, worker_seed


def make_venv(cfg: TrainConfig, levels, scenario, num_envs: int, seed):
    """The batched environments the config's policy plays: the hierarchy's, or Flat MAPPO's."""
    kind = FlatVecEnv if cfg.hierarchy == "flat_mappo" else HierarchyVecEnv
    return kind(scenario, num_envs, levels, seed=seed)


def rule_actions(rule: ScriptedPolicy, heads, obs: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """A scripted rule's actions (n, H): its pick on every head; where it has none, the first
    feasible entry (as the `scripted` method plays it)."""
    z = rule(obs, mask, None)[0]
    act, _ = heads.sample(torch.from_numpy(np.where(z > -1e8, 0.0, -20.0)), torch.from_numpy(mask), greedy=True)
    return act.numpy()


# ====================================================================================== playing
@dataclass
class Decisions:
    """One level's turn at one step. The fields after `actions` are set where its actors chose
    (not a rule, not random play): what collection stores and the export check compares."""
    rows: object                      # venv.observe(level): every row, null ones included
    live: np.ndarray                  # the rows that decide (not null)
    actions: np.ndarray               # (rows, heads), -1 on null rows: what venv.act takes
    env: np.ndarray | None = None     # (live,) each deciding row's environment and agent
    agent: np.ndarray | None = None
    obs: torch.Tensor | None = None   # (live, D), (live, A)
    mask: torch.Tensor | None = None
    state: tuple | None = None        # each deciding agent's actor state (h, c) before the decision
    logits: torch.Tensor | None = None  # (live, A)
    logp: torch.Tensor | None = None  # (live,) joint log-prob of the action taken


class Players:
    """Every level's agents in a batch of environments: each level plays its actors (carrying each
    agent's recurrent state), its scripted rule (`rules`, greedy) or uniform random masked play
    (`random`). `behaviour`: the behaviour copies (collection) rather than the trained actors.
    `state`: the (h, c) dicts to carry, per level (n_envs, n_agents, layers, hidden); zeros when
    not given."""

    def __init__(self, models: dict, num_envs: int, n_agents: dict, *, behaviour: bool = False, rules: dict | None = None,
                 random: tuple = (), greedy: bool = False, generator: torch.Generator | None = None,
                 state: tuple[dict, dict] | None = None):
        self.models, self.behaviour, self.rules, self.random = models, behaviour, rules or {}, random
        self.greedy, self.generator = greedy, generator
        if state is None:
            h = {lv: torch.zeros(num_envs, n, *models[lv].actor_state(1)[0].shape[1:]) for lv, n in n_agents.items()}
            state = h, {lv: torch.zeros_like(x) for lv, x in h.items()}
        self.h, self.c = state

    def decide(self, level: str, rows) -> Decisions:
        m = self.models[level]
        live = np.flatnonzero(~rows.null)
        d = Decisions(rows, live, np.full((len(rows.env), m.heads.count), -1, np.int64))
        if not live.size:
            return d
        if level in self.random:
            mask = torch.from_numpy(rows.mask[live])
            act, _ = m.heads.sample(torch.zeros(mask.shape), mask, generator=self.generator)
        elif level in self.rules:
            d.actions[live] = rule_actions(self.rules[level], m.heads, rows.obs[live], rows.mask[live])
            return d
        else:
            d.env, d.agent = rows.env[live], rows.agent[live]
            et, at = torch.from_numpy(d.env), torch.from_numpy(d.agent)
            d.obs, d.mask = torch.from_numpy(rows.obs[live]), torch.from_numpy(rows.mask[live])
            with torch.no_grad():
                d.state = self.h[level][et, at], self.c[level][et, at]
                logits, (h, c) = m.run_actors(m.behaviour if self.behaviour else m.actors, d.obs[:, None],
                                              d.mask[:, None], d.state, at)
                d.logits = logits[:, 0]
                act, d.logp = m.heads.sample(d.logits, d.mask, greedy=self.greedy, generator=self.generator)
            self.h[level][et, at], self.c[level][et, at] = h, c
        d.actions[live] = act.numpy()
        return d

    def end_episode(self, env: int) -> None:
        for lv in self.h:
            self.h[lv][env] = self.c[lv][env] = 0.0  # recurrent state reset at the episode's end


def play_step(venv, players: Players, record=None) -> list:
    """One simulation step: each level decides in turn (CCA, BA, UA, or Flat MAPPO's one; the last
    one's act steps the simulator), `record(level, decisions)` seeing each before it acts. Returns
    the episodes that ended (`venv.finished`; their agents' states already reset)."""
    for lv in venv.agent_levels:
        decisions = players.decide(lv, venv.observe(lv))
        if record is not None:
            record(lv, decisions)
        venv.act(lv, decisions.actions)
    for end in venv.finished:
        players.end_episode(end.env)
    return venv.finished


# ====================================================================================== collection
class Collector:
    """The environments and everything that lives across rollouts: each agent's actor and critic
    state, the episode statistics, the sampling generator. Pickled whole into a checkpoint, so a
    resumed run continues the very same episodes (its attributes are the checkpoint's format)."""

    def __init__(self, cfg: TrainConfig, levels, scenario, models: dict, team: Team = SOLO):
        self.cfg = cfg
        # the run's environments, whatever the number of workers: this worker's share of one seed root
        streams = np.random.SeedSequence([cfg.seed, 1]).spawn(cfg.num_envs)[team.share(cfg.num_envs)]
        B = self.num_envs = len(streams)
        self.venv = make_venv(cfg, levels, scenario, B, streams)
        self.venv.reset()
        self.n_agents = dict(self.venv.n_agents)
        self.actor_h = {lv: torch.zeros(B, n, *models[lv].actor_state(1)[0].shape[1:]) for lv, n in self.n_agents.items()}
        self.actor_c = {lv: torch.zeros_like(h) for lv, h in self.actor_h.items()}
        self.critic_h = {lv: models[lv].critic_state(B)[0] for lv in self.n_agents}  # one per environment
        self.critic_c = {lv: torch.zeros_like(h) for lv, h in self.critic_h.items()}
        self.generator = torch.Generator().manual_seed(worker_seed(cfg.seed, team.rank))
        self.episode_return = {lv: np.zeros(B) for lv in self.venv.agent_levels}  # level reward, mean over its agents
        self.env_steps = 0

    def collect(self, models: dict, teachers: dict | None = None, rules: dict | None = None) -> tuple[dict, np.ndarray, dict]:
        """One rollout. Returns per trained level the transitions (dict of arrays), the critic-input
        table (steps * B, C) and episode statistics. With `teachers` (a scripted policy per level,
        kickstarting), each decision also stores the teacher's action on the same observation; the
        levels in `rules` (`rule_levels`) play their scripted rule and store nothing."""
        rules = rules or {}
        cfg, venv, B, T = self.cfg, self.venv, self.num_envs, self.cfg.rollout_steps
        players = Players(models, B, self.n_agents, behaviour=True, rules=rules, generator=self.generator,
                          state=(self.actor_h, self.actor_c))
        table = np.zeros((T, B, venv.critic_size), np.float32)
        tracks = {lv: _LevelTracks(B, n, T) for lv, n in self.n_agents.items() if lv not in rules}
        stats = {"episodes": 0, "J": [], "return": {lv: [] for lv in venv.agent_levels}, "terminated": 0}
        for step in range(T):
            critic_in = torch.from_numpy(venv.critic_inputs().astype(np.float32))  # once per step, all levels
            table[step] = critic_in.numpy()

            def record(lv, d):
                if d.logits is not None:
                    self._record(models[lv], tracks[lv], d, step * B, critic_in, teachers[lv] if teachers else None)
            ends = play_step(venv, players, record)
            self.env_steps += B
            for lv in venv.agent_levels:
                self.episode_return[lv] += venv.rewards[lv].mean(axis=1)
            for end in ends:
                self._end_episode(end, models, tracks, stats)
        # the rollout's end: every open transition bootstrapped from the state reached (exact, see
        # training/train.py's docstring, the critic)
        critic_in = torch.from_numpy(venv.critic_inputs().astype(np.float32))
        for lv, tr in tracks.items():
            e, a = np.nonzero(tr.open >= 0)
            if e.size:
                value = self._bootstrap(models[lv], lv, critic_in[e], e, a)
                elapsed = venv.t[e] - venv.last[lv][e, a]
                tr.transitions.close(tr.open[e, a], venv.acc[lv][e, a], elapsed, value, terminated=False, continues=False)
        return ({lv: {**tr.transitions.finish(), "critic": tr.critic_steps.finish()} for lv, tr in tracks.items()},
                table.reshape(T * B, -1), stats)

    def _record(self, m: LevelModels, tr: _LevelTracks, d: Decisions, table_offset: int, critic_in: torch.Tensor,
                teacher: ScriptedPolicy | None) -> None:
        """One level's decisions (its actors chose) as transitions: the critic trunk once per
        environment where the level decides, a value per agent; each agent's previous transition
        closed at this decision."""
        lv, rows, e, a = m.level, d.rows, d.env, d.agent
        envs, row_env = np.unique(e, return_inverse=True)
        envs_t = torch.from_numpy(envs)
        with torch.no_grad():
            ch0, cc0 = self.critic_h[lv][envs_t], self.critic_c[lv][envs_t]
            v_env, (ch1, cc1) = m.run_critics(critic_in[envs_t][:, None], (ch0, cc0))
        v = v_env[torch.from_numpy(row_env), 0, torch.from_numpy(a)].numpy()  # each deciding agent's (normalised) value
        value = m.to_value(v.astype(np.float64))
        reward, elapsed, first = rows.reward[d.live], rows.elapsed[d.live], rows.first[d.live]
        prev = tr.open[e, a]
        closes = prev >= 0
        tr.transitions.close(prev[closes], reward[closes], elapsed[closes], value[closes], terminated=False, continues=True)
        # a sequence starts at the agent's first decision of the rollout or the episode, or every seq_len
        seq_len = self.cfg.seq_len
        starts = (prev < 0) | first | (tr.since[e, a] >= seq_len)
        tr.since[e, a] = np.where(starts, 1, tr.since[e, a] + 1)
        critic_starts = (tr.since_critic[envs] == 0) | (tr.since_critic[envs] >= seq_len)
        tr.since_critic[envs] = np.where(critic_starts, 1, tr.since_critic[envs] + 1)
        critic_step = tr.critic_steps.add(envs, table_offset + envs, critic_starts, (ch0, cc0))
        obs, mask = rows.obs[d.live], rows.mask[d.live]
        taught = m.heads.rule_actions(teacher(obs, mask, None)[0], mask) if teacher else None
        tr.open[e, a] = tr.transitions.add(e, a, critic_step[row_env], obs, mask, d.actions[d.live], d.logp.numpy(),
                                           value, v, starts, d.state, first, taught)
        self.critic_h[lv][envs_t], self.critic_c[lv][envs_t] = ch1, cc1

    def _bootstrap(self, m: LevelModels, lv: str, critic_in: torch.Tensor, e: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The critic's value of a state that ends a transition without a decision (time limit,
        rollout end): critic_in (n, C) the final global input of row i's environment e[i], one
        trunk step from each environment's state (not advanced), agent a[i]'s value."""
        envs, first, row_env = np.unique(e, return_index=True, return_inverse=True)
        envs_t = torch.from_numpy(envs)
        with torch.no_grad():
            v, _ = m.run_critics(critic_in[torch.from_numpy(first)][:, None],
                                 (self.critic_h[lv][envs_t], self.critic_c[lv][envs_t]))
        return m.to_value(v[torch.from_numpy(row_env), 0, torch.from_numpy(a)].numpy().astype(np.float64))

    def _end_episode(self, end, models: dict, tracks: dict, stats: dict) -> None:
        b = end.env
        for lv, tr in tracks.items():  # every open transition closed: no bootstrap, or the time limit's
            agents = np.flatnonzero(tr.open[b] >= 0)
            if agents.size:
                if end.truncated:
                    critic_in = torch.from_numpy(end.critic.astype(np.float32))[None].expand(agents.size, -1)
                    value = self._bootstrap(models[lv], lv, critic_in, np.full(agents.size, b), agents)
                else:
                    value = np.zeros(agents.size)
                tr.transitions.close(tr.open[b, agents], end.reward[lv][agents], end.elapsed[lv][agents], value,
                                     terminated=end.terminated, continues=False)
            tr.open[b] = -1
            tr.since_critic[b] = 0
        stats["episodes"] += 1
        stats["terminated"] += int(end.terminated)
        stats["J"].append(end.metrics["J"])
        for lv in self.venv.agent_levels:
            stats["return"][lv].append(self.episode_return[lv][b])
            self.episode_return[lv][b] = 0.0
            self.critic_h[lv][b] = self.critic_c[lv][b] = 0.0  # (the actors' states are play_step's to reset)


class _LevelTracks:
    """One level's rollout as it is recorded: its transitions, its critic steps, each agent's open
    transition and how long each open sequence is."""

    def __init__(self, B: int, n_agents: int, T: int):
        self.transitions = _Buffer(T * B * n_agents)
        self.critic_steps = _CriticSteps()
        self.open = np.full((B, n_agents), -1, np.int64)  # each agent's transition awaiting its next decision
        self.since = np.zeros((B, n_agents), np.int64)  # decisions since the agent's sequence opened
        self.since_critic = np.zeros(B, np.int64)  # per environment, critic steps likewise; 0: the next opens one


class _Buffer:
    """One level's transitions of a rollout, in the order they were taken, with the recurrent
    states stored at sequence starts only."""

    def __init__(self, capacity: int):
        self.n = 0
        self.cap = capacity
        self.f = {k: np.zeros(capacity, t) for k, t in (
            ("env", np.int64), ("agent", np.int64), ("critic_step", np.int64), ("logp", np.float32), ("value", np.float64),
            ("value_norm", np.float32), ("starts", bool), ("reward", np.float64), ("elapsed", np.int64),
            ("next_value", np.float64), ("terminated", bool), ("continues", bool), ("closed", bool),
            ("first", bool))}
        self.obs, self.mask, self.action = [], [], []
        self.teacher: list = []  # the scripted teacher's actions (kickstarting), -1: none
        self.states: list = []  # (index, actor h, actor c) of each sequence start

    def add(self, env, agent, critic_step, obs, mask, action, logp, value, value_norm, starts, actor_state, first,
            teacher=None):
        k = len(env)
        idx = np.arange(self.n, self.n + k)
        f = self.f
        f["env"][idx], f["agent"][idx], f["critic_step"][idx] = env, agent, critic_step  # where its value target sits
        f["logp"][idx], f["value"][idx], f["value_norm"][idx], f["starts"][idx] = logp, value, value_norm, starts
        f["first"][idx] = first
        self.obs.append(obs)
        self.mask.append(mask)
        self.action.append(action)
        self.teacher.append(np.full_like(action, -1) if teacher is None else teacher)
        s = np.flatnonzero(starts)
        if s.size:
            self.states.append((idx[s], actor_state[0][s], actor_state[1][s]))
        self.n += k
        return idx

    def close(self, idx, reward, elapsed, next_value, terminated, continues):
        f = self.f
        f["reward"][idx], f["elapsed"][idx], f["next_value"][idx] = reward, elapsed, next_value
        f["terminated"][idx], f["continues"][idx], f["closed"][idx] = terminated, continues, True

    def finish(self) -> dict:
        n = self.n
        out = {k: v[:n] for k, v in self.f.items()}
        if n:
            out["obs"], out["mask"], out["action"], out["teacher"] = (
                np.concatenate(x) for x in (self.obs, self.mask, self.action, self.teacher))
            idx = np.concatenate([s[0] for s in self.states])
            out["state_index"] = idx
            out["states"] = [torch.cat([s[j] for s in self.states]) for j in range(1, 3)]
        return out


class _CriticSteps:
    """One level's critic steps of a rollout: each environment at each step where some of the
    level's agents decide (one trunk step, whatever the number of agents), with the trunk's state
    stored at sequence starts."""

    def __init__(self):
        self.n = 0
        self.env, self.table_row, self.starts = [], [], []
        self.states: list = []  # (index, critic h, critic c) of each sequence start

    def add(self, env, table_row, starts, state) -> np.ndarray:
        idx = np.arange(self.n, self.n + len(env))
        self.env.append(env)
        self.table_row.append(table_row)  # the row of the critic-input table
        self.starts.append(starts)
        s = np.flatnonzero(starts)
        if s.size:
            self.states.append((idx[s], state[0][s], state[1][s]))
        self.n += len(env)
        return idx

    def finish(self) -> dict:
        if not self.n:
            return {"env": np.zeros(0, np.int64)}
        return {"env": np.concatenate(self.env), "table_row": np.concatenate(self.table_row),
                "starts": np.concatenate(self.starts), "state_index": np.concatenate([s[0] for s in self.states]),
                "states": [torch.cat([s[j] for s in self.states]) for j in (1, 2)]}


# ====================================================================================== validation
def validate(models: dict, cfg: TrainConfig, levels, scenario, replace_random: tuple = (), team: Team = SOLO,
             replace_scripted: tuple = ()) -> dict:
    """Play of the current actors on the validation seeds, one episode each: argmax (as
    `hmappo=DIR`), or sampled with a fixed seed when `validation.greedy` is false; the actors
    batched over environments (the exported policies run each agent at batch 1; the same math,
    last bits aside). Levels in `replace_random` play uniformly over their masks instead, those in
    `replace_scripted` (and the config's `rule_levels`) the scripted rule (firefight/runtime/runner.py::
    ScriptedPolicy, greedy). With workers, each plays every `workers`-th seed (sampled play then
    draws from other streams)."""
    replace_scripted = (*replace_scripted, *cfg.rule_levels)
    lo, hi = cfg.validation.seeds
    seeds = list(range(lo, hi + 1))[team.rank::team.size]
    mine = validation_episodes(models, cfg, levels, scenario, replace_random, seeds, replace_scripted) if seeds else []
    results = [r for part in team.gather(mine) for r in part]
    J = np.array([r["J"] for r in results])
    return {"val_J_median": float(np.median(J)), "val_J_mean": float(np.mean(J)),
            "val_completion_min_median": float(np.median([r["mission_time_min"] for r in results])),
            "val_containment_mean": float(np.mean([r["containment_pct"] for r in results])),
            "val_seeds": f"{lo}-{hi}"}


def validation_episodes(models: dict, cfg: TrainConfig, levels, scenario, replace_random: tuple, seeds: list,
                        replace_scripted: tuple = ()) -> list:
    """One episode's metrics (J, completion, containment) per seed, in the seeds' order."""
    caps = levels.capacities_for(scenario.name)
    venv = make_venv(cfg, levels, scenario, len(seeds), 0)
    venv.reset(seeds)
    players = Players(models, len(seeds), venv.n_agents, rules={lv: ScriptedPolicy(lv, caps) for lv in replace_scripted},
                      random=replace_random, greedy=cfg.validation.greedy, generator=torch.Generator().manual_seed(12345))
    results: dict[int, dict] = {}
    for _ in range(cfg.validation.max_steps or scenario.step_limit):
        for end in play_step(venv, players):
            results.setdefault(end.env, end.metrics)
        if len(results) == len(seeds):
            break
    cut = {"J": float("nan"), "mission_time_min": float("nan"), "containment_pct": float("nan")}  # cut short by max_steps
    return [{k: results.get(b, cut)[k] for k in cut} for b in range(len(seeds))]
