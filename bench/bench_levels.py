"""Observation and mask building from messages, per agent, for one benchmark step.

    python bench/bench_levels.py [--steps 200] [--seed 0] [--repeat 3]

Runs a scripted static episode through the bus (firefight/runtime/env.py), where every agent (1 CCA, 3 BAs,
10 UAs) keeps its own world view rebuilt from messages, as the ROS nodes do, and times:
  (a) every agent taking in the step's world state (a second set of 14 agents, reset from the same
      layout, is fed each world state, so the intake is timed alone);
  (b) each level's observations and masks at the steps that level decides (`env.observe`).
JSON decoding of the world state is timed apart (transport; each node decodes its own copy). One core.
"""

from __future__ import annotations

import argparse
import os
import time

from firefight_msgs_json import WorldState, decode, encode
from firefight.runtime.env import LEVELS, HierarchicalEnv
from firefight.runtime.runner import scripted
from sim_node.scenario import load_scenario


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    sc = load_scenario("static")
    env, shadow = HierarchicalEnv(sc), HierarchicalEnv(sc)
    method = scripted(env.caps)
    env.use(method.policies, method.greedy)
    agents = [a for lv in LEVELS for a in shadow.agents[lv]]
    t_decode = t_intake = 0.0
    t_obs = {lv: 0.0 for lv in LEVELS}
    n = 0
    for _ in range(args.repeat):
        env.reset(args.seed)
        for a in agents:
            a.reset(env.host.layout)
        while not env.done and env.t < args.steps:
            world = env.host.world
            raw = encode(world)
            t0 = time.perf_counter()
            decode(raw, WorldState)
            t1 = time.perf_counter()
            for a in agents:
                a.receive(world)
            t_decode += t1 - t0
            t_intake += time.perf_counter() - t1
            for level in LEVELS:
                t0 = time.perf_counter()
                turns = env.observe(level)
                t_obs[level] += time.perf_counter() - t0
                env.act(level, {t.agent: env.agents[level][t.agent].choose(t) for t in turns})
            n += 1
    us = 1e6 / n
    print(f"static seed {args.seed}, {n // args.repeat} steps x {args.repeat}, one core, mean per step:")
    print(f"  JSON decode of the world state, one node  {t_decode * us:7.1f} us (transport, not counted)")
    print(f"  14 agents take in the world state         {t_intake * us:7.1f} us")
    for lv, label in (("cca", "1 CCA, every 6th step"), ("ba", "3 BAs, every 2nd step"), ("ua", "10 UAs, every step")):
        print(f"  {label:<22} obs and masks      {t_obs[lv] * us:7.1f} us")
    print(f"  all agents, from messages                 {(t_intake + sum(t_obs.values())) * us:7.1f} us")


if __name__ == "__main__":
    main()
