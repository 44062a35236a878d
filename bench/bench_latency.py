"""Single-decision latency per method and scale (paper Table 15 / Fig. 8) and replanning time
after new-hotspot events (Fig. 6).

    python bench/bench_latency.py [--seeds 3] [--methods greedy,astar_greedy,scripted,ga,optimizer]
                                  [--out out/latency]
    python bench/bench_latency.py --methods scripted,hmappo=random   # the exported hierarchy, observations included

`hmappo=DIR` times a policy folder as `firefight eval` runs it (every agent at batch 1, one torch
thread, its observation built), `hmappo=random` a randomly initialised folder of the paper's shape
per scale (training/export.py --random).

Single-decision latency = mean per-step decision time x the method's decision interval (paper
§5.6): Greedy, A*+Greedy, the GA and the optimiser decide every 6 steps (their minute's decision
is timed: Greedy's assignment, A*+Greedy's route planning, the GA's model set-up and 500
generations, the optimiser's solve; the per-step sortie state machine is the UAVs' own and is not);
the hierarchy's levels decide every 1, 2 and 6 steps, so its interval is taken as 1 step and the
per-step time is all levels' decisions (docs/assumptions.md, 'Latency'). A*+Greedy does all its
grid work inside its timed decisions (indexing the episode's raster, every A* search), so nothing is
left out of its figure.
Each method first runs one untimed episode (seed 1000000) of the suite, so numba's loading of
compiled code is not counted (the optimiser: one scale-small episode per process, `WARM_ONCE`). Wall-clock times on a shared machine: compare rows measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from firefight.evaluation.methods import make_method
from sim_node.scenario import load_scenario

PAPER_MS = {  # Table 15 as the text gives it (small -> large; medium not given)
    "greedy": {"scale-small": 0.05, "scale-large": 0.12},
    "astar_greedy": {"scale-small": 0.53, "scale-large": 47.75},
    "scripted": {},
    "ga": {"scale-small": 261.52, "scale-large": 2491.89},
    "optimizer": {},
    "hmappo": {"scale-small": 0.63, "scale-large": 0.79},  # the paper's H-MAPPO-LSTM, RTX 4090 workstation
}
INTERVAL = {"greedy": 6, "astar_greedy": 6, "scripted": 1, "ga": 6, "optimizer": 6, "hmappo": 1}
GOAL_SHARE = {"astar_greedy": 0.5, "ga": 1.0}  # A*+Greedy <= half the paper's; GA <= the paper's
GOAL_MS = {"hmappo": 0.5}  # <= 0.5 ms per step at every scale on this CPU, observations included
METHODS = ("greedy", "astar_greedy", "scripted", "ga", "optimizer")


# The optimiser keeps nothing between solves (OR-Tools builds each model afresh): its warm-up only
# loads numba's kernels, which are the process's, so it warms up once, on scale-small, and not
# with a whole episode per suite (one on scale-large takes many minutes of solves).
WARM_ONCE = {"optimizer"}
_warmed: set[str] = set()
_RANDOM_FOLDERS = tempfile.TemporaryDirectory()  # hmappo=random's folders, removed at exit


def measure(method_name: str, suite: str, seeds: list[int]) -> dict:
    sc = load_scenario(suite)
    name = method_name.partition("=")[0]
    if method_name == "hmappo=random":  # the paper's shape, random weights, this scale's capacities
        from firefight.training.export import export_random
        folder = Path(_RANDOM_FOLDERS.name) / suite
        export_random(folder, suite, 0)
        method_name = f"hmappo={folder}"
    m = make_method(method_name, sc)
    if method_name not in WARM_ONCE:
        m.run(1_000_000)  # warm-up: load the compiled kernels and the method's per-scale buffers
    elif method_name not in _warmed:
        make_method(method_name, load_scenario("scale-small")).run(1_000_000)
        _warmed.add(method_name)
    holder = m.policy if hasattr(m, "policy") else m.method
    holder.decision_times.clear()
    holder.replan_times.clear()
    steps = 0
    for seed in seeds:
        steps += m.run(seed).metrics["steps"]
    per_step = sum(holder.decision_times) / steps
    out = {"method": name, "suite": suite, "seeds": seeds, "steps": steps,
           "single_decision_ms": 1000 * per_step * INTERVAL[name],
           "replan_ms": [1000 * x for x in holder.replan_times], "paper_ms": PAPER_MS[name].get(suite)}
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--out", default="out/latency")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    seeds = list(range(args.seeds))
    methods = args.methods.split(",")
    rows = [measure(m, s, seeds) for s in ("scale-small", "scale-medium", "scale-large") for m in methods]
    replans = [measure(m, s, seeds[:1]) for s in ("dynamic-low", "dynamic-medium", "dynamic-high") for m in methods]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "latency.json").write_text(json.dumps({"scale": rows, "replanning": replans}, indent=1))
    lines = ["| method | scale | single-decision latency (ms) | paper (ms) | goal: A*+Greedy <= half the paper's, GA <= the paper's, hmappo <= 0.5 ms |",
             "|---|---|---|---|---|"]
    for r in rows:
        paper = PAPER_MS[r["method"]].get(r["suite"])
        goal = ""
        bound = GOAL_MS.get(r["method"], GOAL_SHARE[r["method"]] * paper if r["method"] in GOAL_SHARE and paper else None)
        if bound is not None:
            goal = f"{'met' if r['single_decision_ms'] <= bound else 'MISSED'} (<= {bound:.3g})"
        lines.append(f"| {r['method']} | {r['suite']} | {r['single_decision_ms']:.3f} | "
                     f"{'' if paper is None else paper} | {goal} |")
    lines += ["", "| method | suite | replanning after a new hotspot, median [min, max] ms | events |", "|---|---|---|---|"]
    for r in replans:
        v = r["replan_ms"]
        cell = f"{np.median(v):.3f} [{min(v):.3f}, {max(v):.3f}]" if v else "-"
        lines.append(f"| {r['method']} | {r['suite']} | {cell} | {len(v)} |")
    table = "\n".join(lines) + "\n"
    (out / "latency.md").write_text(table)
    print(f"seeds {seeds}, one core\n" + table)


if __name__ == "__main__":
    main()
