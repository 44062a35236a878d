"""Policies per level and the loop that runs the hierarchy for one episode.

A level policy has the shape of the exported TorchScript policy (batch-first):
    logits, state = policy(obs (B, D) float32, mask (B, A) bool, state)
`initial_state(n)` gives the recurrent state for n agents (None for memoryless ones). Each agent
draws its actions from the masked heads with its own seeded generator (or greedily) and keeps its
own recurrent state (hierarchy/agent.py), so learned, scripted and random policies are
interchangeable and every run is reproducible.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from base_node import ba as BA
from command_center_node import cca as CCA
from firefight_msgs_json import WorldState
from hierarchy.env import LEVELS, HierarchicalEnv
from hierarchy.trace import step_line
from sim_node.episode import EpisodeResult, History, state_bytes
from sim_node.metrics import episode_metrics
from uav_node import ua as UA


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


def torchscript(folder, levels, scenario, greedy: bool = True) -> HierarchyMethod:
    """Exported TorchScript policies (training/policy_folder.py) as the nodes run them: every agent
    its own loaded module at batch 1, on one torch thread; argmax, or sampled with each agent's
    seeded generator when not greedy. Refuses a folder exported for another observation spec
    (PolicyFolderError naming both hashes)."""
    from training.policy_folder import load_policy_folder, use_one_thread
    folder = load_policy_folder(folder, levels, scenario.name)
    use_one_thread()
    policies = {"cca": [folder.policy("cca", 0)],
                "ba": [folder.policy("ba", j) for j in range(scenario.n_bases)],
                "ua": [folder.policy("ua", i) for i in range(scenario.n_uavs)]}
    return HierarchyMethod("hmappo" if greedy else "hmappo_sample", policies, greedy=greedy)


def agent_policy(spec: str, level: str, agent: int, levels, scenario, sample: bool = False):
    """One agent's policy from a node's `policy` parameter: "scripted", "random" or a policy folder;
    returns (policy, greedy). A folder's policy is argmax unless `sample`."""
    caps = levels.capacities_for(scenario.name)
    if spec == "scripted":
        return ScriptedPolicy(level, caps), True
    if spec == "random":
        return RandomPolicy(), False
    from training.policy_folder import load_policy_folder, use_one_thread
    folder = load_policy_folder(spec, levels, scenario.name)
    use_one_thread()
    return folder.policy(level, agent), not sample


# transport fields: differ between runs and processes without the episode differing (docs/spaces.md)
TRANSPORT_FIELDS = ("sender", "boot_id", "seq")


def run_hierarchy(env: HierarchicalEnv, method: HierarchyMethod, seed: int, *,
                  trace: str | Path | None = None, record: bool = False) -> EpisodeResult:
    """One episode of the hierarchy, each agent choosing with its own copy of its level's policy;
    the same seed gives the same episode."""
    env.use(method.policies, method.greedy)
    env.reset(seed)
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
                t0 = time.perf_counter()
                agents = env.agents[level]
                actions = {turn.agent: agents[turn.agent].choose(turn) for turn in env.observe(level)}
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
                out.write(json.dumps(step_line(log.step, log.decided, log.messages, log.dropped, log.commands[0],
                                               env.sim.so[0, :, 0], env.rewards)) + "\n")
    finally:
        if out:
            out.close()
    metrics = episode_metrics(env.sim, 0)
    metrics["method"] = method.name
    if env.host.injections:
        metrics["injections"] = env.host.schedule.summary()
    if env.host.schedule.links:
        metrics["link_fallbacks"] = dict(env.fallbacks.counts)
    metrics["trajectory_sha256"] = digest.hexdigest()
    return EpisodeResult(metrics, history, env.sim)
