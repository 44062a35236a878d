"""Policies per level and the loop that runs the hierarchy for one episode.

A level policy has the shape of the exported TorchScript policy (batch-first):
    logits, state = policy(obs (B, D) float32, mask (B, A) bool, state)
`initial_state(n)` gives the recurrent state for n agents (None for memoryless ones). Actions are
drawn from the masked heads with one seeded generator per agent (or greedily), so learned,
scripted and random policies are interchangeable and every run is reproducible.

Heads per level (SPEC §2): CCA K heads of M bases; BA a UAV head then a hotspot head; UA a
macro-action head then a source head that counts only with goto_water. The joint
log-probability is the sum over the applicable heads (paper §4.1).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import msgspec
import numpy as np

from base_node import ba as BA
from command_center_node import cca as CCA
from firefight_msgs_json import WorldState
from hierarchy.env import LEVELS, HierarchicalEnv, Turn
from sim_node.episode import EpisodeResult, History, state_bytes
from sim_node.metrics import episode_metrics
from uav_node import ua as UA

LEVEL_ID = {"cca": 0, "ba": 1, "ua": 2}


def masked_pick(logits: np.ndarray, mask: np.ndarray, rng: np.random.Generator | None) -> tuple[int, float]:
    """Sample (or argmax when rng is None) one head; returns (index, log-probability)."""
    z = np.where(mask, logits.astype(np.float64), -np.inf)
    z = z - z.max()
    p = np.exp(z)
    p /= p.sum()
    if rng is None:
        k = int(np.argmax(np.where(mask, logits, -np.inf)))
    else:
        k = int(np.searchsorted(np.cumsum(p), rng.random() * p.sum(), side="right"))
        k = min(k, len(p) - 1)
        while not mask[k]:  # guard against rounding at the cumulative sum's edges
            k -= 1
    return k, float(np.log(p[k]))


def select(turn: Turn, logits: np.ndarray, caps, rng) -> tuple[object, float]:
    """Turn a level's logits into its structured action and joint log-probability."""
    if turn.null:
        return None, 0.0
    m = turn.mask
    if turn.level == "cca":
        K, M = caps.hotspots, caps.bases
        action = np.full(K, -1, np.int64)
        logp = 0.0
        for s in range(K):
            head = m[s * M:(s + 1) * M]
            if head.any():
                action[s], lp = masked_pick(logits[s * M:(s + 1) * M], head, rng)
                logp += lp
        return action, logp
    if turn.level == "ba":
        n = caps.ba_uavs
        u, lu = masked_pick(logits[:n], m[:n], rng)
        h, lh = masked_pick(logits[n:], m[n:], rng)
        return (u, h), lu + lh
    macro, lm = masked_pick(logits[:UA.N_MACRO], m[:UA.N_MACRO], rng)
    if macro == 0:  # goto_water: the source head applies
        src, ls = masked_pick(logits[UA.N_MACRO:], m[UA.N_MACRO:], rng)
        return (macro, src), lm + ls
    return (macro, 0), lm


class RandomPolicy:
    """Uniform over the feasible actions of every head."""

    def initial_state(self, n):
        return None

    def __call__(self, obs, mask, state):
        return np.zeros(mask.shape, np.float32), state


class ScriptedPolicy:
    """The scripted rule of one level (CCA: nearest base with load balance; BA: nearest available
    UAV to the most urgent pending hotspot; UA: the reference behaviour), from obs and mask only."""

    def __init__(self, level: str, caps):
        self.level, self.caps = level, caps

    def initial_state(self, n):
        return None

    def __call__(self, obs, mask, state):
        if self.level == "cca":
            return CCA.scripted_logits(obs, mask, self.caps), state
        if self.level == "ba":
            return BA.scripted_logits(obs, mask, self.caps.ba_uavs), state
        return UA.scripted_logits(obs, mask, self.caps.ua_sources), state


@dataclass
class HierarchyMethod:
    """A method for `firefight sim/eval`: one policy per level, sampled or greedy."""
    name: str
    policies: dict
    greedy: bool = False
    flight_mode: str = "planned"
    decision_times: list = field(default_factory=list)  # s per step: every level's decisions
    replan_times: list = field(default_factory=list)    # s, steps whose world state had a new hotspot


def scripted(caps) -> HierarchyMethod:
    return HierarchyMethod("scripted", {lv: ScriptedPolicy(lv, caps) for lv in LEVELS}, greedy=True)


def random_masked(caps) -> HierarchyMethod:
    return HierarchyMethod("random", {lv: RandomPolicy() for lv in LEVELS})


def _agent_rng(seed: int, level: str, agent: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, 7, LEVEL_ID[level], agent])))


# transport fields: differ between runs and processes without the episode differing (docs/spaces.md)
TRANSPORT_FIELDS = ("sender", "boot_id", "seq")


def _message_record(msg) -> dict:
    return msgspec.to_builtins(msg)


def run_hierarchy(env: HierarchicalEnv, method: HierarchyMethod, seed: int, *,
                  trace: str | Path | None = None, record: bool = False) -> EpisodeResult:
    """One episode of the hierarchy; the same seed gives the same episode."""
    import hashlib
    env.reset(seed)
    caps = env.caps
    n_agents = {"cca": 1, "ba": env.n_bases, "ua": env.n_uav}
    rngs = {lv: [None if method.greedy else _agent_rng(seed, lv, a) for a in range(n_agents[lv])]
            for lv in LEVELS}
    states = {lv: [method.policies[lv].initial_state(1) for _ in range(n_agents[lv])] for lv in LEVELS}
    digest = hashlib.sha256(state_bytes(env.sim, 0))
    history = History() if record else None
    if history is not None:
        history.record(env.sim, 0)
    out = open(trace, "w") if trace else None
    try:
        while not env.done:
            spent = 0.0
            arrival = any(m.hotspot_appear_step and m.step in m.hotspot_appear_step
                          for m in env.log.messages if isinstance(m, WorldState))
            for level in LEVELS:
                actions = {}
                t0 = time.perf_counter()
                for turn in env.observe(level):
                    if turn.null:
                        actions[turn.agent] = None
                        continue
                    logits, states[level][turn.agent] = method.policies[level](
                        turn.obs[None], turn.mask[None], states[level][turn.agent])
                    actions[turn.agent], _ = select(turn, np.asarray(logits)[0], caps, rngs[level][turn.agent])
                spent += time.perf_counter() - t0  # the decision only; act (and the sim) not timed
                env.act(level, actions)
            method.decision_times.append(spent)
            if arrival:
                method.replan_times.append(spent)
            log = env.finished_log
            digest.update(state_bytes(env.sim, 0))
            if history is not None:
                history.record(env.sim, 0)
            if out:
                out.write(json.dumps({
                    "step": log.step,
                    "decided": log.decided,
                    "messages": [_message_record(m) for m in log.messages],
                    "commands": log.commands[0].tolist(),
                    "refused": env.sim.so[0, :, 0].tolist(),
                    "rewards": {"cca": env.rewards["cca"], "ba": env.rewards["ba"].tolist(),
                                "ua": env.rewards["ua"].tolist()},
                }) + "\n")
    finally:
        if out:
            out.close()
    metrics = episode_metrics(env.sim, 0)
    metrics["method"] = method.name
    metrics["trajectory_sha256"] = digest.hexdigest()
    return EpisodeResult(metrics, history, env.sim)
