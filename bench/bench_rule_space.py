"""How low the hierarchy's median J goes with every level on a rule (docs/journal.md, 'How low the hierarchy goes on rules alone'):

    .venv/bin/python bench/bench_rule_space.py [--suite static] [--seeds 10000-10019]

No network is involved. Beside `reference` and `greedy` (sim-level rules, not hierarchies) on the
same seeds, the `scripted` hierarchy (firefight/runtime/runner.py::ScriptedPolicy) with one thing changed:

- the decision intervals (levels.yaml `intervals`; the paper's: CCA every 6 steps, BA every 2);
- the CCA rule's load-balance weight (`cycle` of command_center_node/cca.py::scripted_logits; 1 is
  the scripted rule's, 0 is the nearest base alone);
- the BA's matching (base_node/ba.py::scripted_logits takes the first pending hotspot, the most
  urgent, and the available UAV that can drop on it soonest): `uav_first` gives the first available
  UAV (the observation's order: more fuel, then nearer), preferring one with water, its nearest
  pending hotspot, as `reference` does for every loaded UAV; `soonest_pair` gives the pair, over all
  available UAVs and pending hotspots, that can drop soonest.

Validation seeds only (10000+): what it shows informs choices. About 2 minutes on static.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


import msgspec
import numpy as np

from base_node import ba as BA
from command_center_node import cca as CCA
from firefight.evaluation.harness import parse_seeds
from firefight.evaluation.methods import make_method
from firefight.levels.config import load_levels
from firefight.runtime.env import LEVELS, HierarchicalEnv
from firefight.policies import ScriptedPolicy
from firefight.runtime.runner import HierarchyMethod, run_hierarchy
from sim_node import core as C
from sim_node.scenario import ScenarioError, load_scenario


class CcaRule(ScriptedPolicy):
    """The scripted CCA with another load-balance weight."""

    def __init__(self, caps, cycle: float):
        super().__init__("cca", caps)
        self.cycle = cycle

    def __call__(self, obs, mask, state):
        return CCA.scripted_logits(obs, mask, self.caps, self.cycle), state


class BaRule(ScriptedPolicy):
    """A BA matching other than the scripted rule's (see the module docstring)."""

    def __init__(self, caps, matching: str):
        super().__init__("ba", caps)
        self.matching = matching

    def __call__(self, obs, mask, state):
        n_uav = self.caps.ba_uavs
        n_hot = mask.shape[1] - n_uav
        n_src = (obs.shape[1] - BA.HOT_W * n_hot - BA.UAV_W * n_uav - BA.STATUS_W) // BA.SRC_W
        _, o_uav, o_src, _ = BA.offsets(n_hot, n_uav, n_src)
        logits = np.full(mask.shape, -1e9, np.float32)
        for r in range(obs.shape[0]):
            hot, uav = np.flatnonzero(mask[r, n_uav:]), np.flatnonzero(mask[r, :n_uav])
            if hot.size == 0 or uav.size == 0:
                continue
            u = obs[r, o_uav:o_src].reshape(n_uav, BA.UAV_W)[uav]
            hx, hy = obs[r, BA.HOT_W * hot], obs[r, BA.HOT_W * hot + 1]
            if self.matching == "uav_first":
                i = int(np.flatnonzero(u[:, BA.UAV_WATER] > 0)[0]) if (u[:, BA.UAV_WATER] > 0).any() else 0
                h = int(np.argmin(np.hypot(hx - u[i, BA.UAV_DX], hy - u[i, BA.UAV_DY])))
            else:  # soonest_pair: the scripted rule's distance, over every pending hotspot
                src = obs[r, o_src:o_src + BA.SRC_W * n_src].reshape(n_src, BA.SRC_W)
                cost = BA.drop_distances(u, src, hx, hy)
                i, h = np.unravel_index(int(np.argmin(cost)), cost.shape)
            logits[r, uav[i]] = 0.0
            logits[r, n_uav + hot[h]] = 0.0
        return logits, state


def hierarchy_runs(scenario, levels, seeds, cca=None, ba=None) -> list[dict]:
    env = HierarchicalEnv(scenario, levels)
    policies = {lv: ScriptedPolicy(lv, env.caps) for lv in LEVELS}
    if cca is not None:
        policies["cca"] = CcaRule(env.caps, cca)
    if ba is not None:
        policies["ba"] = BaRule(env.caps, ba)
    method = HierarchyMethod("rules", policies, greedy=True)
    return [with_bases_per_hotspot(run_hierarchy(env, method, s, record=True)) for s in seeds]


def with_bases_per_hotspot(result) -> dict:
    """The episode's metrics and, of the hotspots dropped on, how many took drops from UAVs of
    two or more bases (`bases_2plus`, `hotspots_dropped_on`)."""
    drops = result.history.arrays()["drops"]                 # (steps, N): hotspot dropped on, -1 none
    home = result.sim.ui[0, :, C.HOME]
    bases = {}
    for step, uav in zip(*np.nonzero(drops >= 0)):
        bases.setdefault(int(drops[step, uav]), set()).add(int(home[uav]))
    return {**result.metrics, "bases_2plus": sum(len(b) >= 2 for b in bases.values()),
            "hotspots_dropped_on": len(bases)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--suite", default="static")
    p.add_argument("--seeds", default="10000-10019", help="validation seeds: A-B or A,B,C")
    args = p.parse_args(argv)
    try:
        seeds = parse_seeds(None, args.seeds, None)
    except ValueError as e:
        p.error(str(e))
    if min(seeds) < 10000:
        p.error("--seeds: validation seeds (10000+) only")
    try:
        scenario = load_scenario(args.suite)
    except ScenarioError as e:
        p.error(f"--suite: {e}")
    levels = load_levels()

    def every(cca: int, ba: int):
        return msgspec.structs.replace(levels, intervals=msgspec.structs.replace(levels.intervals, cca_steps=cca,
                                                                                   ba_steps=ba))
    rows = [(name, [with_bases_per_hotspot(make_method(name, scenario).run(s, record=True)) for s in seeds])
            for name in ("reference", "greedy")]
    rows.append(("scripted (CCA every 6 steps, BA every 2, cycle 1, BA most urgent first)",
                 hierarchy_runs(scenario, levels, seeds)))
    for cca, ba in ((6, 1), (2, 1), (1, 1)):
        rows.append((f"scripted, CCA every {cca}, BA every {ba}", hierarchy_runs(scenario, every(cca, ba), seeds)))
    for cycle in (0.0, 0.5, 2.0):
        rows.append((f"scripted, CCA cycle {cycle:g}", hierarchy_runs(scenario, levels, seeds, cca=cycle)))
    for matching in ("uav_first", "soonest_pair"):
        rows.append((f"scripted, BA {matching}", hierarchy_runs(scenario, levels, seeds, ba=matching)))
    print(f"{args.suite}, seeds {args.seeds}: comprehensive cost J\n")
    print("| rules | J median [IQR] | mean | timed out | mission time median (min) | drops median | fuel median (t) "
          "| hotspots dropped on by UAVs of 2+ bases |\n|---|---|---|---|---|---|---|---|")
    for name, metrics in rows:
        js = np.array([m["J"] for m in metrics])
        print(f"| {name} | {np.median(js):.2f} [{np.percentile(js, 25):.2f}, {np.percentile(js, 75):.2f}] "
              f"| {js.mean():.1f} | {sum(m['timed_out'] for m in metrics)} of {len(metrics)} "
              f"| {np.median([m['mission_time_min'] for m in metrics]):.1f} "
              f"| {np.median([m['drops'] for m in metrics]):.1f} | {np.median([m['fuel_t'] for m in metrics]):.2f} "
              f"| {100 * sum(m['bases_2plus'] for m in metrics) / sum(m['hotspots_dropped_on'] for m in metrics):.0f} "
              "% |",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
