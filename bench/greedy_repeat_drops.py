"""How often Greedy's drops on a hotspot come from the UAV that made the previous drop there, under
the two readings of its "idle" UAV (docs/assumptions.md, 'Calibration readings').

    python bench/greedy_repeat_drops.py [--seeds 0-5] [--suite static]

Reading (a) counted an empty UAV flying to refill after its drop as idle, so the UAV that had just
dropped, being nearest, was sent back sortie after sortie; reading (b), adopted, counts only UAVs
doing nothing (standby at base, or holding with a full tank).
"""

from __future__ import annotations

import argparse

import numpy as np

from firefight.baselines.greedy import GreedyPolicy
from firefight.evaluation.harness import parse_seeds
from sim_node import core as C
from sim_node.episode import run_episode
from sim_node.scenario import load_scenario


class GreedyAnyUnassigned(GreedyPolicy):
    """Reading (a): every UAV without an assignment is idle (as before the calibration)."""
    name = "greedy (a)"

    def decide(self, sim, b):
        water = sim.uf[b, :, C.WATER].copy()
        sim.uf[b, :, C.WATER] = sim.params[C.P_WATER_CAP]  # every unassigned UAV counts as ready
        try:
            super().decide(sim, b)
        finally:
            sim.uf[b, :, C.WATER] = water


def repeat_share(result) -> tuple[int, int]:
    """(drops whose hotspot's previous drop came from the same UAV, drops with a previous drop)."""
    last, repeats, counted = {}, 0, 0
    for drops in result.history.drops:
        for i, k in enumerate(drops):
            if k < 0:
                continue
            if k in last:
                counted += 1
                repeats += last[k] == i
            last[k] = i
    return repeats, counted


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="0-5")
    ap.add_argument("--suite", default="static")
    args = ap.parse_args()
    sc = load_scenario(args.suite)
    for policy in (GreedyAnyUnassigned, GreedyPolicy):
        shares, js = [], []
        for seed in parse_seeds(None, args.seeds, None):
            res = run_episode(sc, seed, policy(), record=True)
            r, n = repeat_share(res)
            shares.append(r / max(1, n))
            js.append(res.metrics["J"])
        print(f"{policy.name:<12} repeat drops by the same UAV: {np.round(np.array(shares) * 100).astype(int).tolist()} % "
              f"(seeds {args.seeds}); median J {np.median(js):.1f}")


if __name__ == "__main__":
    main()
