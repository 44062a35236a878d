"""Environment steps per second of the whole hierarchy, everything but the networks: world state ->
messages -> every agent's observation and mask -> decoded commands -> simulator step, with masked
uniform random actions, on one core.

    python bench/bench_hierarchy.py [--episodes 3] [--batch 16] [--against REV]

Two paths, measured side by side in one run:
  per-agent  HierarchicalEnv: one agent object per CCA/BA/UA, each rebuilding its view from the
             messages the bus routes to it (what the ROS graph runs, one process per node);
  batched    HierarchyVecEnv at B environments: one builder call per level over every deciding
             agent of every environment (the training path), actions drawn per head at once.
`--against REV` also runs the per-agent measurement on git revision REV (checked out into a
temporary worktree; its HierarchicalEnv must have the same observe/act API), so a change is
compared with what came before it on the same machine at the same time.
Static suite: the per-agent path runs whole episodes of layout seeds 0..episodes-1; the batched
path runs as many env-steps, its finished episodes reset to fresh seeds as in training.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
LEVELS = ("cca", "ba", "ua")


def _pick(turn, caps, gen):
    """A uniform masked action for one turn (per head), or None for a null turn."""
    if turn.null:
        return None
    m = turn.mask
    z = np.where(m, gen.random(m.shape), -1.0)
    if turn.level == "cca":
        heads = z.reshape(caps.hotspots, caps.bases)
        return np.where(m.reshape(caps.hotspots, caps.bases).any(1), heads.argmax(1), -1)
    n = caps.ba_uavs if turn.level == "ba" else 5
    return int(z[:n].argmax()), int(z[n:].argmax())


def per_agent(episodes: int) -> dict:
    from firefight.runtime.env import HierarchicalEnv
    from sim_node.scenario import load_scenario
    env = HierarchicalEnv(load_scenario("static"))
    gen = np.random.default_rng(0)
    env.reset(99)  # warm-up: numba's loading and compiling are not timed
    for _ in range(60):
        for level in LEVELS:
            env.act(level, {t.agent: _pick(t, env.caps, gen) for t in env.observe(level)})
    n = 0
    t0 = time.perf_counter()
    for seed in range(episodes):
        env.reset(seed)
        while not env.done:
            for level in LEVELS:
                env.act(level, {t.agent: _pick(t, env.caps, gen) for t in env.observe(level)})
            n += 1
    wall = time.perf_counter() - t0
    return {"steps": n, "wall_s": wall, "steps_per_s": n / wall}


def _batched_actions(level, rows, caps, gen):
    n = len(rows.env)
    z = np.where(rows.mask, gen.random(rows.mask.shape), -1.0)
    if level == "cca":
        valid = rows.mask.reshape(n, caps.hotspots, caps.bases).any(axis=2)
        return np.where(valid, z.reshape(n, caps.hotspots, caps.bases).argmax(axis=2), -1)
    k = caps.ba_uavs if level == "ba" else 5
    return np.stack([z[:, :k].argmax(1), z[:, k:].argmax(1)], axis=1)


def batched(batch: int, total: int) -> dict:
    from firefight.runtime.vec_env import HierarchyVecEnv
    from sim_node.scenario import load_scenario
    venv = HierarchyVecEnv(load_scenario("static"), batch, seed=0)
    gen = np.random.default_rng(0)
    venv.reset()
    for _ in range(60):  # warm-up
        for level in LEVELS:
            venv.act(level, _batched_actions(level, venv.observe(level), venv.caps, gen))
    n = 0
    t0 = time.perf_counter()
    venv.reset()
    while n < total:
        for level in LEVELS:
            venv.act(level, _batched_actions(level, venv.observe(level), venv.caps, gen))
        n += batch
    wall = time.perf_counter() - t0
    return {"steps": n, "wall_s": wall, "steps_per_s": n / wall, "batch": batch}


def against(rev: str, episodes: int) -> dict:
    """The per-agent measurement on another revision, in a temporary worktree."""
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "tree"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), rev], check=True,
                       capture_output=True)
        try:
            # numba's cache folders are keyed by the kernels' sources, so REV's share this tree's root
            cache = os.environ.get("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
            env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_CACHE_DIR=cache)
            code = ("import importlib.util, json; "
                    f"spec = importlib.util.spec_from_file_location('b', {str(ROOT / 'bench' / 'bench_hierarchy.py')!r}); "
                    "b = importlib.util.module_from_spec(spec); spec.loader.exec_module(b); "
                    f"print(json.dumps(b.per_agent({episodes})))")
            out = subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, check=True,
                                 capture_output=True, text=True)
            return json.loads(out.stdout.strip().splitlines()[-1])
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], capture_output=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--against", metavar="REV", help="also measure the per-agent path at this git revision")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    print(f"static, seeds 0-{args.episodes - 1}, masked random actions, one core")
    rows = []
    if args.against:
        rows.append((f"per-agent at {args.against}", against(args.against, args.episodes)))
    mine = per_agent(args.episodes)
    rows.append(("per-agent (HierarchicalEnv)", mine))
    rows.append((f"batched (HierarchyVecEnv, B={args.batch})", batched(args.batch, mine["steps"])))
    for name, r in rows:
        print(f"  {name:<34} {r['steps_per_s']:8.0f} env-steps/s  ({r['steps']} steps in {r['wall_s']:.2f} s)")
    if args.against:
        old, new = rows[0][1]["steps_per_s"], rows[1][1]["steps_per_s"]
        print(f"  per-agent now / at {args.against}: {new / old:.2f}x (goal >= 0.5x)")
    print(f"  batched goal >= 3000 env-steps/s: {'met' if rows[-1][1]['steps_per_s'] >= 3000 else 'MISSED'}")


if __name__ == "__main__":
    main()
