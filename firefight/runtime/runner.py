"""The hierarchy as a method (one policy per level: firefight/policies.py) and the loop that runs
it for one episode on the in-process bus. Each agent draws its actions from the masked heads with
its own seeded generator (or greedily) and keeps its own recurrent state (firefight/levels/agent.py),
so learned, scripted and random policies are interchangeable and every run is reproducible.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from firefight.policies import RandomPolicy, ScriptedPolicy, load_policy_folder, use_one_thread
from firefight_msgs_json import WorldState
from firefight.runtime.env import LEVELS, HierarchicalEnv
from firefight.runtime.trace import step_line
from sim_node.episode import EpisodeResult, History, state_bytes
from sim_node.metrics import episode_metrics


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
    """Exported TorchScript policies (firefight/policies.py) as the nodes run them: every agent
    its own loaded module at batch 1, on one torch thread; argmax, or sampled with each agent's
    seeded generator when not greedy. Refuses a folder exported for another observation spec
    (PolicyFolderError naming both hashes)."""
    folder = load_policy_folder(folder, levels, scenario.name)
    use_one_thread()
    policies = {"cca": [folder.policy("cca", 0)],
                "ba": [folder.policy("ba", j) for j in range(scenario.n_bases)],
                "ua": [folder.policy("ua", i) for i in range(scenario.n_uavs)]}
    return HierarchyMethod("hmappo" if greedy else "hmappo_sample", policies, greedy=greedy)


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
