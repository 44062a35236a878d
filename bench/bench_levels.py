"""Observation and mask building for one benchmark step, from messages (issue 3's budget).

    python bench/bench_levels.py [--steps 200] [--seed 0]

Records the world-state messages of a scripted static episode, then, per recorded step, times
(a) `WorldView.update` from the decoded message and (b) building every observation and mask the
step needs: 1 CCA, 3 BAs and 10 UAs (all levels decide at a step that is a multiple of 6).
JSON decoding is timed apart (transport). One core. Goal: (a) + (b) <= 100 us per step.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from firefight_msgs_json import WorldState, decode, encode
from hierarchy.env import LEVELS, HierarchicalEnv
from hierarchy.runner import scripted, select
from sim_node.scenario import load_scenario


def record(env, method, seed, steps):
    env.reset(seed)
    worlds, states = [], []
    while not env.done and len(worlds) < steps:
        worlds.append(encode(next(m for m in env.log.messages if isinstance(m, WorldState))))
        states.append((env.assigned.copy(), env.tasks.copy(), env.base_avail.copy()))
        for level in LEVELS:
            acts = {}
            for t in env.observe(level):
                logits, _ = method.policies[level](t.obs[None], t.mask[None], None)
                acts[t.agent] = None if t.null else select(t, np.asarray(logits)[0], env.caps, None)[0]
            env.act(level, acts)
    return worlds, states


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    env = HierarchicalEnv(load_scenario("static"))
    worlds, states = record(env, scripted(env.caps), args.seed, args.steps)
    t_decode = t_view = t_obs = 0.0
    n = 0
    for _ in range(args.repeat):
        env.view.load(env.layout_msg)
        for raw, (assigned, tasks, avail) in zip(worlds, states):
            env.assigned[:], env.tasks[:], env.base_avail[:] = assigned, tasks, avail
            t0 = time.perf_counter()
            msg = decode(raw, WorldState)
            t1 = time.perf_counter()
            env.view.update(msg)
            t2 = time.perf_counter()
            env._observe_cca()
            env._observe_ba()
            env._observe_ua()
            t3 = time.perf_counter()
            t_decode += t1 - t0
            t_view += t2 - t1
            t_obs += t3 - t2
            n += 1
    us = 1e6 / n
    total = (t_view + t_obs) * us
    print(f"static seed {args.seed}, {len(worlds)} recorded steps x {args.repeat}, one core:")
    print(f"  JSON decode of the world state      {t_decode * us:7.1f} us (transport, not counted)")
    print(f"  WorldView.update from the message   {t_view * us:7.1f} us")
    print(f"  1 CCA + 3 BA + 10 UA obs and masks  {t_obs * us:7.1f} us")
    print(f"  per step, from messages             {total:7.1f} us ({'meets' if total <= 100 else 'MISSES'} goal 100 us)")


if __name__ == "__main__":
    main()
