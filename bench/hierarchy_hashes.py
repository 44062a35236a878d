"""Trajectory hashes of the hierarchy's scripted and random methods over seeds of every suite,
checked against (or written to) a reference file: the regression check for changes that must not
change any episode.

    python bench/hierarchy_hashes.py --check tests/data/hierarchy_sha256.json [--seeds 20]
    python bench/hierarchy_hashes.py --write FILE [--seeds 20]

tests/test_agents.py checks seeds 0-1 of every suite in CI; this runs all of them on both cores.
The file was first written before the agents were split out of the environment (6f2b12e), and all
280 episodes still matched after it; it is rewritten only with a change meant to change episodes
(the calibration's readings), named in that commit.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor

from sim_node.scenario import SUITES, load_scenario

METHODS = ("scripted", "random")


def episode_hash(task) -> tuple:
    suite, method, seed = task
    from firefight.evaluation.methods import make_method
    return suite, method, seed, make_method(method, load_scenario(suite)).run(seed).metrics["trajectory_sha256"]


def main() -> int:
    ap = argparse.ArgumentParser()
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", metavar="FILE")
    mode.add_argument("--write", metavar="FILE")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    tasks = [(s, m, seed) for s in SUITES for m in METHODS for seed in range(args.seeds)]
    t0 = time.perf_counter()
    got: dict = {}
    with ProcessPoolExecutor(args.workers) as pool:
        for suite, method, seed, h in pool.map(episode_hash, tasks, chunksize=2):
            got.setdefault(suite, {}).setdefault(method, {})[str(seed)] = h
    if args.write:
        with open(args.write, "w") as f:
            json.dump(got, f, indent=1, sort_keys=True)
        print(f"wrote {len(tasks)} hashes to {args.write} in {time.perf_counter() - t0:.0f} s")
        return 0
    ref = json.load(open(args.check))
    bad = [(s, m, seed) for s, m, seed in tasks if ref[s][m][str(seed)] != got[s][m][str(seed)]]
    for b in bad:
        print("differs:", *b)
    print(f"{len(tasks)} episodes ({len(SUITES)} suites x {METHODS} x seeds 0-{args.seeds - 1}): "
          f"{len(bad)} differ from {args.check} ({time.perf_counter() - t0:.0f} s)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
