"""What a run is built from, shared by the trainer, the export and the diagnosis: the levels
(levels.yaml with the config's overrides), the scenario, and each level's networks and optimisers."""

from __future__ import annotations

import copy
from pathlib import Path

import msgspec
import numpy as np
import torch

from firefight.levels.config import load_levels
from firefight.levels.obs_spec import level_specs
from firefight.runtime.flat_env import flat_critic_size
from firefight.runtime.vec_env import HierarchyVecEnv
from firefight.training.config import TrainConfig, load_config
from firefight.training.networks import Actor, Critic
from firefight.training.ppo import Heads, ValueNorm
from sim_node.scenario import load_scenario


def levels_for(cfg: TrainConfig):
    """levels.yaml, with the config's alpha override (A5)."""
    levels = load_levels()
    if cfg.alpha is not None:
        ba = msgspec.structs.replace(levels.rewards.ba, alpha=cfg.alpha)
        levels = msgspec.structs.replace(levels, rewards=msgspec.structs.replace(levels.rewards, ba=ba))
    return levels


def scenario_for(cfg: TrainConfig):
    return load_scenario(path=cfg.scenario_file) if cfg.scenario_file else load_scenario(cfg.suite)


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


def build_models(cfg: TrainConfig, levels, scenario) -> dict:
    """Per level (CCA, BA, UA; or Flat MAPPO's one, "flat"), its actors, critics and optimisers."""
    specs = level_specs(levels, scenario.name)
    caps = levels.capacities_for(scenario.name)
    if cfg.hierarchy == "flat_mappo":  # ablation A2: ten UAV agents, one shared critic
        return {"flat": LevelModels("flat", specs["flat"], scenario.n_uavs, flat_critic_size(caps), cfg)}
    n_agents = {"cca": 1, "ba": scenario.n_bases, "ua": scenario.n_uavs}
    return {lv: LevelModels(lv, specs[lv], n_agents[lv], caps.critic, cfg) for lv in HierarchyVecEnv.agent_levels}


def load_run(run_dir) -> tuple:
    """A finished (or checkpointed) run's config, levels, scenario, models with the checkpoint's
    weights, and the checkpoint itself."""
    run_dir = Path(run_dir)
    cfg = load_config(run_dir / "config.yaml")
    levels, scenario = levels_for(cfg), scenario_for(cfg)
    models = build_models(cfg, levels, scenario)
    checkpoint = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    for lv, m in models.items():
        m.load_state_dict(checkpoint["models"][lv])
    return cfg, levels, scenario, models, checkpoint
