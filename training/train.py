"""H-MAPPO-LSTM training, plain PyTorch (paper §4, Algorithm A1). Read top to bottom:

    python training/train.py --config training/configs/hmappo.yaml --out RUN_DIR [--resume]

1. Collect a rollout of `rollout_steps` simulation steps from `num_envs` environments
   (firefight/runtime/vec_env.py). Each level's agents act at their own decision steps (CCA every 6,
   BAs every 2, UAs every step, plus events); a decision is one transition of its agent's track,
   closed at the agent's next decision with the level reward summed over the interval and the
   elapsed steps (discount gamma ** elapsed). Null rows (nothing feasible: a failed UAV under
   repair, a BA with nothing to assign) are no samples and leave the recurrent state as it is.
   An episode's end closes every open transition: terminated -> no bootstrap, time limit ->
   bootstrapped with the critic's value of the final state; the rollout's end is bootstrapped
   the same way. Recurrent states are reset at episode ends and stored at each sequence start.
2. Per level, GAE over each track (training/ppo.py::gae), returns = A + V; ValueNorm.
3. Tracks cut into sequences of `seq_len` decisions (never across an episode start), padded.
4. `epochs` passes, each of `num_minibatches` mini-batches of sequences drawn with probability
   proportional to their mean |advantage| (current rollout only); per level, PPO clip loss with
   entropy bonus on the actor optimiser, MSE on the normalised value target on the critic
   optimiser, grad-norm clip, cosine lr.
5. Old (behaviour) policy: hard copy, or the paper's soft update tau.
6. Log (CSV, optional TensorBoard), validate on seeds 10000+ every N updates, checkpoint.

Workers (`workers: 2`, one process per core): each collects its share of the environments and
computes its gradients on its own rollout; every gradient step averages the gradients over the
workers (and the ValueNorm statistics, and the statistics logged), so all hold the same weights:
synchronous data parallelism, as DD-PPO, over torch.distributed's gloo on loopback. Worker 0 logs,
checkpoints (every worker's collector) and exports; the validation seeds are split between them.

Critic (docs/training.md): a trunk (FC, LSTM) on the paper's 367 global vector
(firefight/runtime/centralised.py, built once per environment step), run once per environment at each step
where the level decides, and a head giving each agent its value through its id (the BA and UA
rewards are per agent). So its recurrent state is the environment's, and its sequences are each
environment's track of critic steps, every agent's target at its own step. The id rather than the
agent's own observation, because a time-limit or rollout-end bootstrap then needs only the final
global state, which the environment reports, so every bootstrap is exact.
"""

from __future__ import annotations

import argparse
import copy
import csv
import hashlib
import math
import os
import pickle
import sys
import time
from pathlib import Path


import msgspec
import numpy as np
import torch
import torch.distributed as dist
import yaml

from firefight.levels.config import load_levels
from firefight.runtime.flat_env import FlatVecEnv, flat_critic_size
from firefight.levels.obs_spec import level_specs
from firefight.policies import ScriptedPolicy
from firefight.runtime.vec_env import HierarchyVecEnv
from sim_node.scenario import load_scenario
from firefight.training.config import TrainConfig, TrainConfigError, load_config, parse_overrides, to_dict
from firefight.training.networks import Actor, Critic
from firefight.training.ppo import (Heads, ValueNorm, chunk_positions, explained_variance, gae, local_moments,
                          normalise_advantages, ppo_policy_loss)


# ====================================================================================== workers
class Team:
    """The training processes and what they share at each step. One worker (the default): no
    process group, every method the identity."""

    def __init__(self, rank: int = 0, size: int = 1):
        self.rank, self.size = rank, size

    @property
    def lead(self) -> bool:
        return self.rank == 0

    def share(self, n: int) -> slice:
        """This worker's slice of n items (environments)."""
        k = n // self.size
        return slice(self.rank * k, (self.rank + 1) * k)

    def average_gradients(self, params) -> None:
        """Every parameter's gradient averaged over the workers. A parameter no worker has a
        gradient for keeps none, so Adam skips it as it would with one worker."""
        if self.size == 1:
            return
        params = list(params)
        flat = torch.cat([p.grad.reshape(-1) if p.grad is not None else p.new_zeros(p.numel()) for p in params])
        has = torch.tensor([p.grad is not None for p in params], dtype=torch.float32)
        dist.all_reduce(flat)
        dist.all_reduce(has)
        flat /= self.size
        offset = 0
        for p, h in zip(params, has.tolist()):
            p.grad = flat[offset:offset + p.numel()].view_as(p) if h else None
            offset += p.numel()

    def moments(self, x: np.ndarray) -> tuple[int, float, float]:
        """(count, mean, mean of squares) of x over every worker's x (ValueNorm's update)."""
        if self.size == 1:
            return local_moments(x)
        t = torch.tensor([x.size, x.sum(), (x ** 2).sum()], dtype=torch.float64)
        dist.all_reduce(t)
        n, total, total_sq = t.tolist()
        return int(n), (total / n if n else 0.0), (total_sq / n if n else 0.0)

    def any(self, flag: bool) -> bool:
        if self.size == 1:
            return bool(flag)
        t = torch.tensor([float(flag)])
        dist.all_reduce(t)
        return bool(t.item() > 0)

    def gather(self, obj) -> list:
        """Every worker's obj, in rank order (small objects: statistics, pickled collectors)."""
        if self.size == 1:
            return [obj]
        out = [None] * self.size
        dist.all_gather_object(out, obj)
        return out


SOLO = Team()


def _join_group(rank: int, size: int, ports) -> None:
    """Worker 0 serves the group's rendezvous store on a port the OS picks (bound, not guessed, so
    nothing else can take it in between) and tells the others through `ports`; all join over loopback."""
    os.environ["GLOO_SOCKET_IFNAME"] = "lo"  # loopback only (the project's network rule)
    if rank == 0:
        store = dist.TCPStore("127.0.0.1", 0, size, is_master=True, wait_for_workers=False)
        for _ in range(size - 1):
            ports.put(store.port)
    else:
        store = dist.TCPStore("127.0.0.1", ports.get(), size, is_master=False)
    dist.init_process_group("gloo", store=store, rank=rank, world_size=size)


def _worker(rank: int, size: int, ports, results, args: tuple) -> None:
    """One training process: joins the group over loopback, trains, worker 0 reports the result."""
    _join_group(rank, size, ports)
    try:
        result = _train(Team(rank, size), *args)
        if rank == 0:
            results.put(result)
        # both done (worker 0 saves and exports last) before either tears the group down: a
        # worker that destroyed it while the other still held its connections was seen to abort
        # ("terminate called without an active exception", 1 run in 8 under load)
        dist.barrier()
    finally:
        dist.destroy_process_group()


def _train_workers(cfg, *args) -> dict:
    """`cfg.workers` processes (spawned: torch and forked threads do not mix), watched until all
    end; one failing stops the others (they would wait for it for ever)."""
    ctx = torch.multiprocessing.get_context("spawn")
    results = ctx.SimpleQueue()
    ports = ctx.SimpleQueue()
    procs = [ctx.Process(target=_worker, args=(rank, cfg.workers, ports, results, (cfg, *args)), daemon=True)
             for rank in range(cfg.workers)]  # daemons: they end with this process
    for proc in procs:
        proc.start()
    result = None
    while any(proc.is_alive() for proc in procs) and not any(proc.exitcode for proc in procs):
        if result is None and not results.empty():
            result = results.get()
        time.sleep(0.2)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
        proc.join()
    failed = [f"worker {rank} exit code {proc.exitcode}" for rank, proc in enumerate(procs) if proc.exitcode]
    if failed:
        raise RuntimeError(f"training workers failed: {', '.join(failed)}")
    return result if result is not None else results.get()


# ====================================================================================== models
class LevelModels:
    """One level's actors (per agent, shared, or shared with ids), their behaviour copies, its
    critic(s) and optimisers."""

    def __init__(self, level: str, spec: dict, n_agents: int, critic_inputs: int, cfg: TrainConfig):
        a, c = cfg.actor, cfg.critic
        self.level, self.n_agents = level, n_agents
        self.heads = Heads(level, spec["heads"])
        self.per_agent_actors = cfg.actors == "per_agent" and n_agents > 1
        ids = n_agents if cfg.actors == "shared_id" and n_agents > 1 else 0
        n_actors = n_agents if self.per_agent_actors else 1
        self.actors = torch.nn.ModuleList(Actor(spec, a.hidden, a.layers, tuple(a.fc), a.channels, a.vector_hidden,
                                                a.core, ids) for _ in range(n_actors))
        self.behaviour = copy.deepcopy(self.actors)  # theta_old, the policy that collects (Algorithm A1)
        # a shared critic gives each agent its value through its id; independent critics (A4) one each
        self.per_agent_critics = cfg.critics == "per_agent" and n_agents > 1
        n_critics, critic_ids = (n_agents, 0) if self.per_agent_critics else (1, n_agents if n_agents > 1 else 0)
        self.critics = torch.nn.ModuleList(Critic(critic_inputs, c.hidden, c.layers, tuple(c.fc), critic_ids, c.core)
                                           for _ in range(n_critics))
        self.actor_opt = torch.optim.Adam(self.actors.parameters(), lr=cfg.lr_actor, eps=1e-5, fused=True)
        self.critic_opt = torch.optim.Adam(self.critics.parameters(), lr=cfg.lr_critic, eps=1e-5, fused=True)
        self.value_norm = ValueNorm() if cfg.value_norm else None

    def actor_state(self, n):
        return self.actors[0].initial_state(n)

    def critic_state(self, n):
        """Zero (h, c), each (n, n_critics, layers, hidden): one per environment, not per agent."""
        z = torch.zeros(n, len(self.critics), self.critics[0].layers, self.critics[0].hidden)
        return z, z.clone()

    def run_actors(self, actors, obs, mask, state, agent):
        """Sequences (n, T, ...) through the right actor per row; state (h, c) of (n, layers, hidden)."""
        if not self.per_agent_actors:
            return actors[0].forward_sequence(obs, mask, state, agent)
        logits = obs.new_zeros(*obs.shape[:2], mask.shape[-1])
        h, c = state[0].clone(), state[1].clone()
        for k in torch.unique(agent).tolist():
            i = (agent == k).nonzero()[:, 0]
            lk, (hk, ck) = actors[k].forward_sequence(obs[i], mask[i], (state[0][i], state[1][i]))
            logits = logits.index_copy(0, i, lk)
            h, c = h.index_copy(0, i, hk), c.index_copy(0, i, ck)
        return logits, (h, c)

    def run_critics(self, x, state):
        """Each environment's global input (n, T, C) through the critic trunk(s) once -> values
        (n, T, n_agents), one per agent; state (h, c) of (n, n_critics, layers, hidden)."""
        if not self.per_agent_critics:
            values, (h, c) = self.critics[0](x, (state[0][:, 0], state[1][:, 0]))
            return values, (h[:, None], c[:, None])
        out = [critic(x, (state[0][:, k], state[1][:, k])) for k, critic in enumerate(self.critics)]
        return (torch.cat([v for v, _ in out], 2),
                (torch.stack([h for _, (h, _) in out], 1), torch.stack([c for _, (_, c) in out], 1)))

    def to_value(self, normalised: np.ndarray) -> np.ndarray:
        return self.value_norm.denormalise(normalised) if self.value_norm else normalised

    def update_behaviour(self, cfg: TrainConfig) -> None:
        with torch.no_grad():
            for old, new in zip(self.behaviour.parameters(), self.actors.parameters()):
                if cfg.old_policy == "hard":
                    old.copy_(new)
                else:
                    old.lerp_(new, cfg.tau)

    def state_dict(self) -> dict:
        return {"actors": self.actors.state_dict(), "behaviour": self.behaviour.state_dict(),
                "critics": self.critics.state_dict(), "actor_opt": self.actor_opt.state_dict(),
                "critic_opt": self.critic_opt.state_dict(),
                "value_norm": self.value_norm.state_dict() if self.value_norm else None}

    def load_state_dict(self, d: dict) -> None:
        self.actors.load_state_dict(d["actors"])
        self.behaviour.load_state_dict(d["behaviour"])
        self.critics.load_state_dict(d["critics"])
        self.actor_opt.load_state_dict(d["actor_opt"])
        self.critic_opt.load_state_dict(d["critic_opt"])
        if self.value_norm:
            self.value_norm.load_state_dict(d["value_norm"])


def levels_for(cfg: TrainConfig):
    """levels.yaml, with the config's alpha override (A5)."""
    levels = load_levels()
    if cfg.alpha is not None:
        ba = msgspec.structs.replace(levels.rewards.ba, alpha=cfg.alpha)
        levels = msgspec.structs.replace(levels, rewards=msgspec.structs.replace(levels.rewards, ba=ba))
    return levels


def scenario_for(cfg: TrainConfig):
    return load_scenario(path=cfg.scenario_file) if cfg.scenario_file else load_scenario(cfg.suite)


def build_models(cfg: TrainConfig, levels, scenario) -> dict:
    """Per level (CCA, BA, UA; or Flat MAPPO's one, "flat"), its actors, critics and optimisers."""
    specs = level_specs(levels, scenario.name)
    caps = levels.capacities_for(scenario.name)
    if cfg.hierarchy == "flat_mappo":  # ablation A2: ten UAV agents, one shared critic
        return {"flat": LevelModels("flat", specs["flat"], scenario.n_uavs, flat_critic_size(caps), cfg)}
    n_agents = {"cca": 1, "ba": scenario.n_bases, "ua": scenario.n_uavs}
    return {lv: LevelModels(lv, specs[lv], n_agents[lv], caps.critic, cfg) for lv in HierarchyVecEnv.agent_levels}


def make_venv(cfg: TrainConfig, levels, scenario, num_envs: int, seed):
    """The batched environments the config's policy plays: the hierarchy's, or Flat MAPPO's."""
    kind = FlatVecEnv if cfg.hierarchy == "flat_mappo" else HierarchyVecEnv
    return kind(scenario, num_envs, levels, seed=seed)


# ====================================================================================== collection
class Collector:
    """The environments and everything that lives across rollouts: each agent's actor and critic
    state, the episode statistics, the sampling generator. Pickled whole into a checkpoint, so a
    resumed run continues the very same episodes."""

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
        cfg, venv, B = self.cfg, self.venv, self.num_envs
        T = cfg.rollout_steps
        table = np.zeros((T, B, venv.critic_size), np.float32)
        buf = {lv: _Buffer(T * B * n) for lv, n in self.n_agents.items()}
        critic_buf = {lv: _CriticSteps() for lv in self.n_agents}
        pending = {lv: np.full((B, n), -1, np.int64) for lv, n in self.n_agents.items()}
        since = {lv: np.zeros((B, n), np.int64) for lv, n in self.n_agents.items()}
        # per environment, the critic steps since its sequence opened; 0: the next one opens one
        since_critic = {lv: np.zeros(B, np.int64) for lv in self.n_agents}
        stats = {"episodes": 0, "J": [], "return": {lv: [] for lv in venv.agent_levels}, "terminated": 0}
        for step in range(T):
            critic_in = torch.from_numpy(venv.critic_inputs().astype(np.float32))  # once per step, all levels
            table[step] = critic_in.numpy()
            for lv in venv.agent_levels:
                m, rows = models[lv], venv.observe(lv)
                actions = np.full((len(rows.env), m.heads.count), -1, np.int64)
                live = np.flatnonzero(~rows.null)
                if live.size and lv in rules:
                    actions[live] = rule_actions(rules[lv], m.heads, rows.obs[live], rows.mask[live])
                elif live.size:
                    e, a = rows.env[live], rows.agent[live]
                    et, at = torch.from_numpy(e), torch.from_numpy(a)
                    # the critic trunk once per environment where the level decides, a value per agent
                    envs, row_env = np.unique(e, return_inverse=True)
                    envs_t = torch.from_numpy(envs)
                    obs = torch.from_numpy(rows.obs[live])[:, None]
                    mask = torch.from_numpy(rows.mask[live])[:, None]
                    with torch.no_grad():
                        h0, c0 = self.actor_h[lv][et, at], self.actor_c[lv][et, at]
                        logits, (h1, c1) = m.run_actors(m.behaviour, obs, mask, (h0, c0), at)
                        act, logp = m.heads.sample(logits[:, 0], mask[:, 0], generator=self.generator)
                        ch0, cc0 = self.critic_h[lv][envs_t], self.critic_c[lv][envs_t]
                        v_env, (ch1, cc1) = m.run_critics(critic_in[envs_t][:, None], (ch0, cc0))
                    v = v_env[torch.from_numpy(row_env), 0, at].numpy()  # each deciding agent's (normalised) value
                    value = m.to_value(v.astype(np.float64))
                    # close each agent's previous transition at this decision
                    prev = pending[lv][e, a]
                    closes = prev >= 0
                    b = buf[lv]
                    b.close(prev[closes], rows.reward[live][closes], rows.elapsed[live][closes], value[closes],
                            terminated=False, continues=True)
                    # a sequence starts at the agent's first decision of the rollout or the episode, or every seq_len
                    starts = (prev < 0) | rows.first[live] | (since[lv][e, a] >= cfg.seq_len)
                    since[lv][e, a] = np.where(starts, 1, since[lv][e, a] + 1)
                    critic_starts = (since_critic[lv][envs] == 0) | (since_critic[lv][envs] >= cfg.seq_len)
                    since_critic[lv][envs] = np.where(critic_starts, 1, since_critic[lv][envs] + 1)
                    critic_step = critic_buf[lv].add(envs, step * B + envs, critic_starts, (ch0, cc0))
                    teacher = (m.heads.rule_actions(teachers[lv](rows.obs[live], rows.mask[live], None)[0], rows.mask[live])
                               if teachers else None)
                    idx = b.add(e, a, critic_step[row_env], rows.obs[live], rows.mask[live], act.numpy(), logp.numpy(),
                                value, v, starts, (h0, c0), rows.first[live], teacher)
                    pending[lv][e, a] = idx
                    self.actor_h[lv][et, at], self.actor_c[lv][et, at] = h1, c1
                    self.critic_h[lv][envs_t], self.critic_c[lv][envs_t] = ch1, cc1
                    actions[live] = act.numpy()
                venv.act(lv, actions)  # the last level's act (UA, or flat) steps the simulator
            self.env_steps += B
            for lv in venv.agent_levels:
                self.episode_return[lv] += venv.rewards[lv].mean(axis=1)
            for end in venv.finished:
                self._end_episode(end, models, buf, pending, since_critic, stats)
        # the rollout's end: every open transition bootstrapped from the state reached (exact, see the docstring)
        critic_in = torch.from_numpy(venv.critic_inputs().astype(np.float32))
        for lv in venv.agent_levels:
            e, a = np.nonzero(pending[lv] >= 0)
            if e.size:
                value = self._bootstrap(models[lv], lv, critic_in[e], e, a)
                elapsed = venv.t[e] - venv.last[lv][e, a]
                buf[lv].close(pending[lv][e, a], venv.acc[lv][e, a], elapsed, value, terminated=False, continues=False)
        return ({lv: {**b.finish(), "critic": critic_buf[lv].finish()} for lv, b in buf.items() if lv not in rules},
                table.reshape(T * B, -1), stats)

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

    def _end_episode(self, end, models, buf, pending, since_critic, stats) -> None:
        b = end.env
        stats["episodes"] += 1
        stats["terminated"] += int(end.terminated)
        stats["J"].append(end.metrics["J"])
        for lv in self.venv.agent_levels:
            stats["return"][lv].append(self.episode_return[lv][b])
            self.episode_return[lv][b] = 0.0
            agents = np.flatnonzero(pending[lv][b] >= 0)
            if agents.size:
                env = np.full(agents.size, b)
                if end.truncated:
                    value = self._bootstrap(models[lv], lv, torch.from_numpy(end.critic.astype(np.float32))[None]
                                            .expand(agents.size, -1), env, agents)
                else:
                    value = np.zeros(agents.size)
                buf[lv].close(pending[lv][b, agents], end.reward[lv][agents], end.elapsed[lv][agents], value,
                              terminated=end.terminated, continues=False)
            pending[lv][b] = -1
            since_critic[lv][b] = 0
            for s in (self.actor_h, self.actor_c, self.critic_h, self.critic_c):
                s[lv][b] = 0.0  # recurrent state reset at the episode's end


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


# ====================================================================================== update
def make_sequences(tr: dict, cfg: TrainConfig, m: LevelModels, reward_clip: float | None,
                   team: Team = SOLO) -> dict | None:
    """GAE per track, then the tracks cut into padded sequences (n_seq, seq_len, ...); and the
    critic's sequences (`critic_*`): each environment's track of critic steps cut the same way,
    with every agent's value target at its own step (n_critic_seq, seq_len, n_agents)."""
    n = len(tr["env"])
    if n == 0:
        if m.value_norm:
            m.value_norm.update(np.zeros(0), team.moments)  # the other workers' targets still count
        return None
    track = tr["env"] * m.n_agents + tr["agent"]
    order = np.argsort(track, kind="stable")  # each track's decisions in time order, tracks contiguous
    reward = tr["reward"][order]
    if reward_clip:
        cap = reward_clip * tr["elapsed"][order]
        reward = np.clip(reward, -cap, cap)
    adv, ret = gae(reward, tr["elapsed"][order], tr["value"][order], tr["next_value"][order],
                   tr["terminated"][order], tr["continues"][order], cfg.gamma, cfg.gae_lambda)
    if m.value_norm:
        m.value_norm.update(ret, team.moments)
    starts = tr["starts"][order]
    chunk, pos = chunk_positions(track[order], starts)
    n_seq, L = int(chunk.max()) + 1, cfg.seq_len
    if pos.max() >= L:
        raise AssertionError("a sequence longer than seq_len: sequence starts were not stored every seq_len")

    def padded(x, fill=0, sorted_already=False):
        """(n, ...) in buffer order (or already in track order) -> (n_seq, L, ...)."""
        out = np.full((n_seq, L, *x.shape[1:]), fill, x.dtype)
        out[chunk, pos] = x if sorted_already else x[order]
        return out

    valid = padded(np.ones(n, bool), False)
    # a decision with one feasible action has log-prob 0 whatever the weights: no policy sample
    choice = padded(m.heads.has_choice(tr["mask"]), False)
    seq = {"obs": padded(tr["obs"]), "mask": padded(tr["mask"], False), "action": padded(tr["action"], -1),
           "teacher": padded(tr["teacher"], -1),
           "logp_old": padded(tr["logp"]), "valid": valid, "choice": choice,
           "value_old": padded(tr["value"]), "returns": padded(ret, sorted_already=True),
           "adv_raw": padded(adv, sorted_already=True)}  # GAE ran on the track-ordered entries
    seq["adv"] = normalise_advantages(seq["adv_raw"], choice)
    first = np.flatnonzero(pos == 0)  # the sorted position of each sequence's first decision
    seq["agent"] = tr["agent"][order][first]
    seq["episode_first"] = padded(tr["first"], False)
    seq["actor_h"], seq["actor_c"] = _stored_states(tr, order[first], "")
    seq["priority"] = np.abs(seq["adv_raw"]).sum(1) / valid.sum(1)

    cr = tr["critic"]
    corder = np.argsort(cr["env"], kind="stable")  # each environment's critic steps in time order
    cchunk, cpos = chunk_positions(cr["env"][corder], cr["starts"][corder])
    n_cseq = int(cchunk.max()) + 1
    if cpos.max() >= L:
        raise AssertionError("a critic sequence longer than seq_len")
    sorted_at = np.empty(len(corder), np.int64)
    sorted_at[corder] = np.arange(len(corder))
    k = sorted_at[tr["critic_step"][order]]  # each decision's critic step, in track order
    cs, cp, agent = cchunk[k], cpos[k], tr["agent"][order]
    seq["critic_table_index"] = np.zeros((n_cseq, L), np.int64)
    seq["critic_table_index"][cchunk, cpos] = cr["table_row"][corder]
    seq["critic_target"] = np.zeros((n_cseq, L, m.n_agents), np.float32)
    seq["critic_target"][cs, cp, agent] = m.value_norm.normalise(ret) if m.value_norm else ret
    seq["critic_valid"] = np.zeros((n_cseq, L, m.n_agents), bool)
    seq["critic_valid"][cs, cp, agent] = True
    seq["critic_value_old"] = np.zeros((n_cseq, L, m.n_agents), np.float32)  # as collected (normalised)
    seq["critic_value_old"][cs, cp, agent] = tr["value_norm"][order]
    seq["critic_h"], seq["critic_c"] = _stored_states(cr, corder[cpos == 0], "critic ")
    seq["critic_priority"] = np.bincount(cs, np.abs(adv), n_cseq) / np.bincount(cs, minlength=n_cseq)
    return seq


def _stored_states(part: dict, rows: np.ndarray, what: str) -> list:
    """The recurrent states a buffer (`_Buffer` or `_CriticSteps`) stored at the sequence starts
    `rows` (its entry indices), in that order."""
    where = np.full(len(part["env"]), -1, np.int64)
    where[part["state_index"]] = np.arange(len(part["state_index"]))
    pick = where[rows]
    if (pick < 0).any():
        raise AssertionError(f"a {what}sequence start without a stored recurrent state")
    return [s[torch.from_numpy(pick)] for s in part["states"]]


def kickstart_at(cfg: TrainConfig, update: int) -> float:
    """The kickstarting weight at an update: kickstart_coef falling linearly to 0 over kickstart_updates."""
    return cfg.kickstart_coef * max(0.0, 1.0 - update / cfg.kickstart_updates) if cfg.kickstart_updates else 0.0


def cosine_at(cfg: TrainConfig, update: int, start: float, final: float) -> float:
    """Cosine from `start` to `final` over total_updates: the lr (paper §5.2), and the entropy
    coefficient when `entropy_final` is set."""
    return final + 0.5 * (start - final) * (1 + math.cos(math.pi * min(update, cfg.total_updates) / cfg.total_updates))


def lr_at(cfg: TrainConfig, update: int, start: float) -> float:
    return cosine_at(cfg, update, start, cfg.lr_final)


def entropy_at(cfg: TrainConfig, update: int) -> float:
    final = cfg.entropy_coef if cfg.entropy_final is None else cfg.entropy_final
    return cosine_at(cfg, update, cfg.entropy_coef, final)


def update_level(m: LevelModels, seq: dict | None, table: torch.Tensor, cfg: TrainConfig, generator: torch.Generator,
                 team: Team = SOLO, kick: float = 0.0, entropy_coef: float | None = None) -> dict:
    """`epochs` x `num_minibatches` PPO steps on one level's sequences; returns mean statistics.
    A worker with no sequences of the level (`seq` None) still takes every step with the others'
    averaged gradients, so the workers' weights stay the same. `kick` > 0 adds that weight of the
    cross-entropy to the teacher's stored actions (kickstarting); `entropy_coef` is the update's
    (entropy_at), cfg.entropy_coef when not given."""
    entropy_coef = cfg.entropy_coef if entropy_coef is None else entropy_coef
    logs = {"policy_loss": [], "value_loss": [], "entropy": [], "clip_frac": [], "approx_kl": []}
    if kick:
        logs.update(kickstart_loss=[], teacher_agreement=[])
    if seq is not None:
        t = {k: (torch.from_numpy(v) if isinstance(v, np.ndarray) else v) for k, v in seq.items()}
        per_batch = max(1, math.ceil(t["obs"].shape[0] / cfg.num_minibatches))
        priority = t["priority"].double() + 1e-8
        critic_per_batch = max(1, math.ceil(t["critic_h"].shape[0] / cfg.num_minibatches))
        critic_priority = t["critic_priority"].double() + 1e-8
    for _ in range(cfg.epochs):
        for _ in range(cfg.num_minibatches):
            m.actor_opt.zero_grad()
            if seq is not None:
                i = torch.multinomial(priority, per_batch, replacement=True, generator=generator)
                valid = t["valid"][i].float()
                logits, _ = m.run_actors(m.actors, t["obs"][i], t["mask"][i], (t["actor_h"][i], t["actor_c"][i]),
                                         t["agent"][i])
                logp, entropy = m.heads.log_prob_entropy(logits, t["mask"][i], t["action"][i])
                choice = t["choice"][i].float()
                pg_loss, clip_frac, approx_kl = ppo_policy_loss(logp, t["logp_old"][i], t["adv"][i].float(), choice,
                                                                cfg.clip)
                entropy_mean = (entropy * choice).sum() / choice.sum().clamp(min=1)
                loss = pg_loss - entropy_coef * entropy_mean
                if kick:  # the learner's own states, labelled by the teacher
                    teacher = t["teacher"][i]
                    logp_teacher, _ = m.heads.log_prob_entropy(logits, t["mask"][i], teacher)
                    taught = choice * (teacher >= 0).any(-1).float()
                    kick_loss = -(logp_teacher * taught).sum() / taught.sum().clamp(min=1)
                    loss = loss + kick * kick_loss
                    greedy, _ = m.heads.sample(logits.detach(), t["mask"][i], greedy=True)
                    agree = (greedy == teacher).all(-1).float()
                    logs["kickstart_loss"].append(float(kick_loss.detach()))
                    logs["teacher_agreement"].append(float((agree * taught).sum() / taught.sum().clamp(min=1)))
                loss.backward()
            team.average_gradients(m.actors.parameters())
            torch.nn.utils.clip_grad_norm_(m.actors.parameters(), cfg.max_grad_norm)
            m.actor_opt.step()

            m.critic_opt.zero_grad()
            if seq is not None:  # mini-batches of environment tracks, by their decisions' mean |advantage|
                j = torch.multinomial(critic_priority, critic_per_batch, replacement=True, generator=generator)
                rows = table[t["critic_table_index"][j]]  # (mb, L, C): the global critic input, built once per env step
                values, _ = m.run_critics(rows, (t["critic_h"][j], t["critic_c"][j]))  # (mb, L, n_agents)
                weight = t["critic_valid"][j].float()
                value_loss = (((values - t["critic_target"][j]) ** 2) * weight).sum() / weight.sum().clamp(min=1)
                value_loss.backward()
            team.average_gradients(m.critics.parameters())
            torch.nn.utils.clip_grad_norm_(m.critics.parameters(), cfg.max_grad_norm)
            m.critic_opt.step()
            if seq is not None:
                for k, v in (("policy_loss", pg_loss), ("value_loss", value_loss), ("entropy", entropy_mean),
                             ("clip_frac", clip_frac), ("approx_kl", approx_kl)):
                    logs[k].append(float(v.detach()))
    if seq is None:
        return {}
    out = {k: float(np.mean(v)) for k, v in logs.items()}
    valid = seq["valid"]
    out["explained_variance"] = explained_variance(seq["value_old"][valid], seq["returns"][valid])
    out["samples"] = int(valid.sum())
    out["choices"] = int(seq["choice"].sum())
    return out


def rule_actions(rule: ScriptedPolicy, heads, obs: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """A scripted rule's actions (n, H): its pick on every head; where it has none, the first
    feasible entry (as the `scripted` method plays it)."""
    z = rule(obs, mask, None)[0]
    act, _ = heads.sample(torch.from_numpy(np.where(z > -1e8, 0.0, -20.0)), torch.from_numpy(mask), greedy=True)
    return act.numpy()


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
    mine = _validation_episodes(models, cfg, levels, scenario, replace_random, seeds, replace_scripted) if seeds else []
    results = [r for part in team.gather(mine) for r in part]
    J = np.array([r["J"] for r in results])
    return {"val_J_median": float(np.median(J)), "val_J_mean": float(np.mean(J)),
            "val_completion_min_median": float(np.median([r["mission_time_min"] for r in results])),
            "val_containment_mean": float(np.mean([r["containment_pct"] for r in results])),
            "val_seeds": f"{lo}-{hi}"}


def _validation_episodes(models: dict, cfg: TrainConfig, levels, scenario, replace_random: tuple, seeds: list,
                         replace_scripted: tuple = ()) -> list:
    """One episode's metrics (J, completion, containment) per seed, in the seeds' order."""
    caps = levels.capacities_for(scenario.name)
    rules = {lv: ScriptedPolicy(lv, caps) for lv in replace_scripted}
    venv = make_venv(cfg, levels, scenario, len(seeds), 0)
    venv.reset(seeds)
    state = {lv: [torch.zeros(len(seeds), n, *models[lv].actor_state(1)[0].shape[1:]) for _ in range(2)]
             for lv, n in venv.n_agents.items()}
    results: dict[int, dict] = {}
    limit = cfg.validation.max_steps or scenario.step_limit
    rng = torch.Generator().manual_seed(12345)
    for _ in range(limit):
        for lv in venv.agent_levels:
            m, rows = models[lv], venv.observe(lv)
            actions = np.full((len(rows.env), m.heads.count), -1, np.int64)
            live = np.flatnonzero(~rows.null)
            if live.size:
                et, at = torch.from_numpy(rows.env[live]), torch.from_numpy(rows.agent[live])
                mask = torch.from_numpy(rows.mask[live])
                with torch.no_grad():
                    if lv in replace_random:
                        act, _ = m.heads.sample(torch.zeros(mask.shape), mask, generator=rng)
                    elif lv in rules:
                        act = torch.from_numpy(rule_actions(rules[lv], m.heads, rows.obs[live], rows.mask[live]))
                    else:
                        h, c = state[lv][0][et, at], state[lv][1][et, at]
                        logits, (h, c) = m.run_actors(m.actors, torch.from_numpy(rows.obs[live])[:, None], mask[:, None],
                                                      (h, c), at)
                        state[lv][0][et, at], state[lv][1][et, at] = h, c
                        act, _ = m.heads.sample(logits[:, 0], mask, greedy=cfg.validation.greedy, generator=rng)
                actions[live] = act.numpy()
            venv.act(lv, actions)
        for end in venv.finished:
            if end.env not in results:
                results[end.env] = end.metrics
            for lv in venv.agent_levels:
                state[lv][0][end.env] = state[lv][1][end.env] = 0.0
        if len(results) == len(seeds):
            break
    cut = {"J": float("nan"), "mission_time_min": float("nan"), "containment_pct": float("nan")}  # cut short by max_steps
    return [{k: results.get(b, cut)[k] for k in cut} for b in range(len(seeds))]


# ====================================================================================== run
def git_commit() -> str:
    from firefight.training.export import _commit
    return _commit()


class Logger:
    """metrics.csv, one row per update (the header grows when a later row brings new columns, e.g.
    the first validation), and optionally TensorBoard."""

    def __init__(self, run_dir: Path, tensorboard: bool):
        self.path = run_dir / "metrics.csv"
        self.rows = list(csv.DictReader(open(self.path))) if self.path.exists() else []
        self.tb = None
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter
                self.tb = SummaryWriter(str(run_dir / "tb"))
            except ImportError:
                print("tensorboard is not installed: CSV only", file=sys.stderr)

    def write(self, row: dict) -> None:
        self.rows.append(row)
        fields = list(dict.fromkeys(k for r in self.rows for k in r))
        tmp = self.path.with_suffix(".tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fields, restval="")
            w.writeheader()
            w.writerows(self.rows)
        tmp.replace(self.path)
        if self.tb:
            for k, v in row.items():
                if isinstance(v, (int, float)) and math.isfinite(v):
                    self.tb.add_scalar(k, v, row["env_steps"])


def worker_seed(seed: int, rank: int) -> int:
    """A worker's seed for its own streams (sampling, mini-batches); worker 0's is the run's, so one
    worker plays exactly as before workers existed."""
    return seed if rank == 0 else int(np.random.SeedSequence([seed, rank]).generate_state(1)[0])


def merge_stats(parts: list) -> dict:
    """The workers' rollout statistics as one."""
    return {"episodes": sum(p["episodes"] for p in parts), "terminated": sum(p["terminated"] for p in parts),
            "J": [j for p in parts for j in p["J"]],
            "return": {lv: [r for p in parts for r in p["return"][lv]] for lv in parts[0]["return"]}}


def merge_update_logs(parts: list) -> dict:
    """The workers' per-level update statistics: means of the means, sums of the counts."""
    out = {}
    for lv in parts[0]:
        logs = [p[lv] for p in parts if p[lv]]
        for k in logs[0] if logs else ():
            out[f"{lv}_{k}"] = (sum(x[k] for x in logs) if k in ("samples", "choices")
                                else float(np.mean([x[k] for x in logs])))
    return out


def weights_digest(models: dict) -> str:
    """A hash of every network's weights (actors, behaviour copies, critics) of the worker."""
    h = hashlib.sha256()
    for lv in sorted(models):
        for part in (models[lv].actors, models[lv].behaviour, models[lv].critics):
            for v in part.state_dict().values():
                h.update(v.detach().numpy().tobytes())
    return h.hexdigest()


def save_checkpoint(path: Path, update: int, models: dict, workers: list) -> None:
    """The models (the same on every worker) and each worker's collector and generators."""
    tmp = path.with_suffix(".tmp")
    torch.save({"update": update, "models": {lv: m.state_dict() for lv, m in models.items()}, "workers": workers}, tmp)
    tmp.replace(path)


def train(cfg: TrainConfig, run_dir, resume: bool = False, quiet: bool = False, export: bool = True,
          stop_after: int | None = None) -> dict:
    """Train (or resume) into run_dir, in `cfg.workers` processes; `stop_after` stops after that
    many updates of this call (checkpointed), as an interrupted run would."""
    args = (Path(run_dir), resume, quiet, export, stop_after)
    return _train(SOLO, cfg, *args) if cfg.workers == 1 else _train_workers(cfg, *args)


def _train(team: Team, cfg: TrainConfig, run_dir: Path, resume: bool, quiet: bool, export: bool,
           stop_after: int | None) -> dict:
    """One worker's training loop (the whole run with one worker)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(cfg.torch_threads)
    torch.manual_seed(cfg.seed)  # the same initial weights on every worker
    levels = levels_for(cfg)
    scenario = scenario_for(cfg)
    models = build_models(cfg, levels, scenario)
    caps = levels.capacities_for(scenario.name)
    teachers = {lv: ScriptedPolicy(lv, caps) for lv in models} if cfg.kickstart_coef else None
    rules = {lv: ScriptedPolicy(lv, caps) for lv in cfg.rule_levels}
    ckpt_path = run_dir / "checkpoint.pt"
    start = 0
    generator = torch.Generator().manual_seed(worker_seed(cfg.seed + 1, team.rank))
    if resume and ckpt_path.exists():
        ck = torch.load(ckpt_path, weights_only=False)
        # a checkpoint from before workers existed holds one process's state at the top level
        workers = ck.get("workers") or [{k: ck[k] for k in ("collector", "generator", "torch_rng")}]
        if len(workers) != team.size:
            raise ValueError(f"{run_dir}: resumed with workers {team.size}, the run has {len(workers)}")
        for lv, m in models.items():
            m.load_state_dict(ck["models"][lv])
        mine = workers[team.rank]
        collector = pickle.loads(mine["collector"])
        if collector.num_envs * team.size != cfg.num_envs:
            raise ValueError(f"{run_dir}: resumed with num_envs {cfg.num_envs}, the run has "
                             f"{collector.num_envs * team.size}")
        collector.cfg = cfg
        generator.set_state(mine["generator"])
        torch.set_rng_state(mine["torch_rng"])
        start = ck["update"]
        if team.lead:
            (run_dir / "config.yaml").write_text(yaml.safe_dump(to_dict(cfg), sort_keys=False))  # what it resumes with
    else:
        collector = Collector(cfg, levels, scenario, models, team)
        if team.lead:
            (run_dir / "config.yaml").write_text(yaml.safe_dump(to_dict(cfg), sort_keys=False))
            (run_dir / "commit.txt").write_text(git_commit() + "\n")
            (run_dir / "metrics.csv").unlink(missing_ok=True)
    logger = Logger(run_dir, cfg.tensorboard) if team.lead else None
    t_run = time.perf_counter()
    last_val: dict = {}
    row: dict = {}
    for update in range(start, cfg.total_updates):
        for m in models.values():
            for g in m.actor_opt.param_groups:
                g["lr"] = lr_at(cfg, update, cfg.lr_actor)
            for g in m.critic_opt.param_groups:
                g["lr"] = lr_at(cfg, update, cfg.lr_critic)
        t0 = time.perf_counter()
        # collection is many small calls: one thread (two thrash here, 6x slower measured under
        # load); the update's large sequence batches get `torch_threads`
        torch.set_num_threads(1)
        kick = kickstart_at(cfg, update)
        transitions, table, stats = collector.collect(models, teachers if kick else None, rules)
        torch.set_num_threads(cfg.torch_threads)
        t1 = time.perf_counter()
        table = torch.from_numpy(table)
        parts = team.gather((stats, collector.env_steps))
        stats, env_steps = merge_stats([p[0] for p in parts]), sum(p[1] for p in parts)
        row = {"update": update + 1, "env_steps": env_steps, "episodes": stats["episodes"],
               "train_J_mean": float(np.mean(stats["J"])) if stats["J"] else float("nan"),
               "terminated_share": stats["terminated"] / stats["episodes"] if stats["episodes"] else float("nan")}
        update_logs, seconds = {}, {}
        for lv in models:
            row[f"{lv}_return"] = float(np.mean(stats["return"][lv])) if stats["return"][lv] else float("nan")
            if lv in rules:
                continue
            seq = make_sequences(transitions[lv], cfg, models[lv], cfg.reward_clip.get(lv), team)
            if lv not in cfg.trained_levels or not team.any(seq is not None):
                continue
            t_level = time.perf_counter()
            update_logs[lv] = update_level(models[lv], seq, table, cfg, generator, team, kick, entropy_at(cfg, update))
            seconds[f"{lv}_update_s"] = time.perf_counter() - t_level
            models[lv].update_behaviour(cfg)
        row.update(merge_update_logs(team.gather(update_logs)) if update_logs else {})
        row.update(seconds)
        t2 = time.perf_counter()
        row.update({"collect_s": t1 - t0, "update_s": t2 - t1, "collect_steps_per_s": cfg.rollout_steps * cfg.num_envs / (t1 - t0),
                    "steps_per_s": cfg.rollout_steps * cfg.num_envs / (t2 - t0), "wall_s": time.perf_counter() - t_run,
                    "lr_actor": lr_at(cfg, update, cfg.lr_actor), "entropy_coef": entropy_at(cfg, update),
                    "kickstart": kick, "workers": team.size})
        done = team.any(update + 1 == cfg.total_updates or (cfg.time_limit_min and row["wall_s"] > 60 * cfg.time_limit_min))
        interrupted = stop_after is not None and update + 1 - start >= stop_after
        if (update + 1) % cfg.validation.every_updates == 0 or done:
            torch.set_num_threads(1)
            last_val = validate(models, cfg, levels, scenario, team=team)
            torch.set_num_threads(cfg.torch_threads)
            row.update(last_val)
        if team.lead:
            logger.write(row)
        if not quiet and team.lead:
            left = (cfg.total_updates - update - 1) * row["wall_s"] / max(1, update + 1 - start)
            print(f"update {update + 1}/{cfg.total_updates}  env-steps {env_steps}  "
                  f"{row['steps_per_s']:.0f} steps/s (collect {row['collect_steps_per_s']:.0f})  ETA {left / 60:.1f} min  "
                  f"train J {row['train_J_mean']:.1f}" + (f"  val J median {last_val['val_J_median']:.1f}" if "val_J_median" in row else ""),
                  flush=True)
        if (update + 1) % cfg.checkpoint_every == 0 or done or interrupted:
            workers = team.gather({"collector": pickle.dumps(collector), "generator": generator.get_state(),
                                   "torch_rng": torch.get_rng_state(),
                                   "weights": weights_digest(models) if team.size > 1 else None})
            if len({w["weights"] for w in workers}) > 1:  # the averaging keeps them equal; never trust it silently
                raise RuntimeError(f"update {update + 1}: the workers' weights differ")
            if team.lead:
                save_checkpoint(ckpt_path, update + 1, models, workers)
        if done or interrupted:
            break
    result = {"run_dir": str(run_dir), "last": row, "validation": last_val}
    if export and team.lead:
        from firefight.training.export import export_run
        export_run(run_dir, run_dir / "policy")
    return result


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="training/train.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", required=True)
    p.add_argument("--out", required=True, metavar="RUN_DIR")
    p.add_argument("--resume", action="store_true", help="continue from RUN_DIR/checkpoint.pt")
    p.add_argument("--no-export", action="store_true", help="skip the policy folder at the end")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=YAML", help="override a config field")
    args = p.parse_args(argv)
    try:
        override = parse_overrides(args.set)
        cfg = load_config(args.config, **override)
        if args.resume and (Path(args.out) / "config.yaml").exists():  # the run's own config, with any --set on top
            cfg = load_config(Path(args.out) / "config.yaml", **override)
    except TrainConfigError as e:
        p.error(str(e))
    train(cfg, args.out, resume=args.resume, quiet=args.quiet, export=not args.no_export)
    return 0


if __name__ == "__main__":
    sys.exit(main())
