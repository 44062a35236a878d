"""Simulator throughput: env steps per second over full static episodes (reference policy).

    python bench/bench_sim.py [--episodes 20] [--batch 64] [--suite static]

Times `FireFightSim.step` alone (the policy is timed apart), single environment and a batch,
pinned to one core, after a warm-up that loads the numba cache. Goal: >= 20,000 steps/s
single and >= 200,000 env-steps/s batched. Also reports reset cost and how much of the time the
UAVs were airborne, since the goal is stated "with every UAV airborne".
"""

from __future__ import annotations

import argparse
import os
import time


from firefight.baselines.reference import ReferencePolicy
from sim_node import core as C
from sim_node.scenario import load_scenario


def run(sc, seeds, batch):
    policy = ReferencePolicy()
    sim = C.FireFightSim(sc, batch)
    t_step = t_policy = t_reset = 0.0
    env_steps = airborne = uav_steps = 0
    for start in range(0, len(seeds), batch):
        chunk = seeds[start:start + batch]
        t0 = time.perf_counter()
        sim.reset(chunk)
        t_reset += time.perf_counter() - t0
        while not sim.done.all():
            live = ~sim.done
            t0 = time.perf_counter()
            cmd = policy(sim)
            t1 = time.perf_counter()
            sim.step(cmd)
            t2 = time.perf_counter()
            t_policy += t1 - t0
            t_step += t2 - t1
            env_steps += int(live.sum())
            airborne += int((sim.ui[live, :, C.AT_BASE] == 0).sum())
            uav_steps += int(live.sum()) * sim.n_uav
    return dict(env_steps=env_steps, step_rate=env_steps / t_step, with_policy=env_steps / (t_step + t_policy),
                reset_ms=1000 * t_reset / len(seeds), airborne=airborne / uav_steps)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--suite", default="static")
    ap.add_argument("--episodes", type=int, default=64)
    ap.add_argument("--batch", type=int, default=64)
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    sc = load_scenario(args.suite)
    seeds = list(range(args.episodes))
    run(sc, seeds[:2], 1)  # warm-up: load compiled kernels
    single = run(sc, seeds, 1)
    batched = run(sc, seeds, args.batch)
    print(f"suite {args.suite}, {args.episodes} full episodes (seeds 0..{args.episodes - 1}), reference policy, one core")
    for name, r, goal in (("single", single, 20_000), (f"batch {args.batch}", batched, 200_000)):
        verdict = "meets" if r["step_rate"] >= goal else "MISSES"
        print(f"  {name:>9}: {r['step_rate']:>10,.0f} env-steps/s sim only ({verdict} goal {goal:,}); "
              f"{r['with_policy']:>9,.0f} with the reference policy; reset {r['reset_ms']:.1f} ms/env; "
              f"{r['env_steps']} env-steps, UAVs airborne {100 * r['airborne']:.1f}% of UAV-steps")
    print(f"  batched / single: {batched['step_rate'] / single['step_rate']:.2f}x")


if __name__ == "__main__":
    main()
