"""Planner variants side by side on the same seeds: the choices made by measurement.

    python bench/bench_variants.py [--suite static] [--seeds 20000-20009] [--variants vrp,lsa,vrp_10x]
                                   [--against vrp] [--workers 2] [--out out/variants]

Each episode is written to OUT/SUITE/VARIANT_SEED.json as it finishes; a second call skips those.

Variants: `vrp` (RoutingPolicy, planners.yaml's budget), `vrp_10x` (10x `solver_solutions`),
`lsa`
(AssignmentPolicy), `ga` (planners.yaml), `ga_warm` (the GA with `warm_start`: last minute's plan
seeds the population). Prints per variant the mean J with a bootstrap 95 % interval, the median J,
timeouts, and the mean and max wall time of one decision (one core per worker; shared machines
are noisy), for the routing variants the search branches per solve and how many solves the branch
limit (`solver_branches`) stopped, and each variant's paired J difference to --against. Choices are made on calibration
seeds (20000+); checks such as the 10x budget are reported on evaluation seeds.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from firefight.baselines.ga import GAPolicy, load_ga_config
from firefight.baselines.optimizer import AssignmentPolicy, RoutingPolicy, load_optimizer_config
from firefight.evaluation.harness import parse_seeds
from sim_node.episode import run_episode
from sim_node.scenario import load_scenario

BUDGET_MULTIPLIER = 10  # J at 10x the iteration budget


def make(variant: str):
    if variant == "ga":
        return GAPolicy(load_ga_config("ga"))
    if variant == "ga_warm":
        return GAPolicy(load_ga_config("ga", warm_start=True))
    base = load_optimizer_config(variant)
    if variant == "vrp":
        return RoutingPolicy(base)
    if variant == "vrp_10x":
        return RoutingPolicy(load_optimizer_config(variant, solver_solutions=BUDGET_MULTIPLIER * base.solver_solutions))
    if variant == "lsa":
        return AssignmentPolicy(base)
    raise ValueError(f"unknown variant {variant!r}")


def run_one(task):
    suite, variant, seed = task
    policy = make(variant)
    m = run_episode(load_scenario(suite), seed, policy).metrics
    d = np.array(policy.decision_times) * 1000
    row = {"variant": variant, "seed": seed, "J": m["J"], "mission_time_min": m["mission_time_min"],
           "timed_out": m["timed_out"], "refused": m["refused_commands"], "decision_ms_mean": float(d.mean()),
           "decision_ms_max": float(d.max())}
    if isinstance(policy, RoutingPolicy):  # the routing search's effort per solve, and the solves its limit stopped
        b = np.array(policy.search_branches or [0])
        row.update(branches_median=float(np.median(b)), branches_max=int(b.max()),
                   solves=len(policy.search_branches), at_branch_limit=int((b > policy.cfg.solver_branches).sum()))
    return row


def bootstrap_mean(x, n=2000, seed=0):
    r = np.random.default_rng(seed)
    means = r.choice(x, (n, len(x))).mean(axis=1)
    return np.percentile(means, [2.5, 97.5])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--suite", default="static")
    ap.add_argument("--seeds", default="20000-20009")
    ap.add_argument("--variants", default="vrp,lsa,vrp_10x")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--against", default="vrp")
    ap.add_argument("--out", default="out/variants")
    args = ap.parse_args()
    seeds = parse_seeds(None, args.seeds, None)
    variants = args.variants.split(",")
    out = Path(args.out) / args.suite
    out.mkdir(parents=True, exist_ok=True)
    path = lambda v, s: out / f"{v}_{s}.json"  # one episode per file: a second call resumes
    tasks = [(args.suite, v, s) for v in variants for s in seeds if not path(v, s).exists()]
    with ProcessPoolExecutor(args.workers) as pool:
        for row in pool.map(run_one, tasks):
            path(row["variant"], row["seed"]).write_text(json.dumps(row))
            print(f"{row['variant']} seed {row['seed']}: J {row['J']:.3f}", flush=True)
    rows = [json.loads(path(v, s).read_text()) for v in variants for s in seeds]
    lines = [f"{args.suite}, seeds {args.seeds}", "",
             "| variant | mean J [95% CI] | median J | timed out | refused | decision ms mean / max |",
             "|---|---|---|---|---|---|"]
    for v in variants:
        rs = [r for r in rows if r["variant"] == v]
        j = np.array([r["J"] for r in rs])
        lo, hi = bootstrap_mean(j)
        lines.append(f"| {v} | {j.mean():.2f} [{lo:.2f}, {hi:.2f}] | {np.median(j):.2f} | "
                     f"{sum(r['timed_out'] for r in rs)}/{len(rs)} | {sum(r['refused'] for r in rs)} | "
                     f"{np.mean([r['decision_ms_mean'] for r in rs]):.1f} / {max(r['decision_ms_max'] for r in rs):.0f} |")
    routed = [r for r in rows if "branches_max" in r]
    if routed:
        lines += ["", "| variant | solves | search branches per solve, median of episodes' medians / max | solves stopped by the branch limit |",
                  "|---|---|---|---|"]
        for v in dict.fromkeys(r["variant"] for r in routed):
            rs = [r for r in routed if r["variant"] == v]
            lines.append(f"| {v} | {sum(r['solves'] for r in rs)} | {np.median([r['branches_median'] for r in rs]):.0f} / "
                         f"{max(r['branches_max'] for r in rs)} | {sum(r['at_branch_limit'] for r in rs)} |")
    if args.against in variants:
        base = {r["seed"]: r["J"] for r in rows if r["variant"] == args.against}
        for v in variants:
            if v != args.against:
                diff = np.array([r["J"] - base[r["seed"]] for r in rows if r["variant"] == v])
                lo, hi = bootstrap_mean(diff)
                lines.append(f"\n{v} - {args.against}, paired J difference: mean {diff.mean():+.2f} "
                             f"[{lo:+.2f}, {hi:+.2f}]; median {np.median(diff):+.2f}")
    text = "\n".join(lines)
    print(text)
    (out / f"{'_'.join(variants)}.md").write_text(text + "\n")


if __name__ == "__main__":
    main()
