"""How well the GA's plan-cost model predicts the simulator, on plans from the GA's final populations.

    python bench/bench_plan_model.py [--suite static] [--seeds 20000-20007] [--at 0,18] [--plans 20]
                                     [--realisations 8] [--config ga] [--out out/plan_model]

For each seed and each decision step in --at, the episode is first run to that step with the GA
policy; the GA is then run once more there, and its final population's distinct plans (the best
--plans by the model's J) are each flown open-loop (no replanning) in the simulator from that state
over the plan horizon, once per spread realisation (the same layout under seeds s, s+1000, ...).
Each plan's model components are compared with the mean over the realisations; the table gives the
median and 90th percentile of the relative error per component (time, fire, fuel) and its signed
median (negative: the model is optimistic). With spread off the model is exact (tests/test_ga.py).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from firefight.baselines.ga import final_population_errors, load_ga_config
from firefight.evaluation.harness import parse_seeds
from sim_node.scenario import load_scenario

COMPONENTS = ("time", "fire", "fuel")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--suite", default="static")
    ap.add_argument("--seeds", default="20000-20007")
    ap.add_argument("--at", default="0,18")
    ap.add_argument("--plans", type=int, default=20)
    ap.add_argument("--realisations", type=int, default=8)
    ap.add_argument("--config", default="ga")
    ap.add_argument("--out", default="out/plan_model")
    args = ap.parse_args()
    sc = load_scenario(args.suite)
    cfg = load_ga_config(args.config)
    rows = []
    for seed in parse_seeds(None, args.seeds, None):
        for at in (int(a) for a in args.at.split(",")):
            rows += final_population_errors(sc, seed, at, cfg, args.plans, args.realisations)
    err = np.array([r["rel_err"] for r in rows])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "plan_model.json").write_text(json.dumps(rows))
    lines = [f"{args.suite}, seeds {args.seeds}, decisions at steps {args.at}, {args.config}: "
             f"{len(rows)} plans x {args.realisations} realisations",
             "", "| component | median rel. error | 90th pct | signed median |", "|---|---|---|---|"]
    for c, name in enumerate(COMPONENTS):
        a = np.abs(err[:, c])
        lines.append(f"| {name} | {np.median(a):.3f} | {np.percentile(a, 90):.3f} | {np.median(err[:, c]):+.3f} |")
    print("\n".join(lines))
    (out / "plan_model.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
