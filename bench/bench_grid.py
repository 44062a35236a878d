"""Grid route queries on the suites' rasters: this project's jump-point A* beside tcod's, side by side.

    python bench/bench_grid.py [--seeds 3]

For every scale, each seed's layout is rasterised (100 m cells) and the shortest route between
every pair of sites (bases, sources, hotspots) is searched with
  - `GridAStar` (firefight/baselines/grid_astar.py; no corner cutting),
  - tcod's A* (`tcod.path.Pathfinder` over a `SimpleGraph` with the same 70/99 step costs; tcod lets
    a diagonal move cut a corner, so its lengths can be a little shorter),
and one full tcod `dijkstra2d` distance map is timed, as the distance-map design would build per
site. Reports the mean and max time per query, measured in the same process, one core, and what
GridAStar costs to set up: its first construction (allocating and writing through the search
buffers, once per process) and loading each layout's grid into it (once per episode).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import tcod.path

from firefight.baselines.astar_greedy import AStarGreedyPolicy
from firefight.baselines.grid_astar import DIAG, SIDE, GridAStar
from sim_node import core as C
from sim_node.scenario import load_scenario


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--tcod-pairs", type=int, default=40, help="pairs per layout timed with tcod's A* (it is slow)")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    GridAStar(np.zeros((4, 4), np.uint8)).cost((0, 0), (3, 3))  # compile outside the timings
    print("| scale | grid | legs | GridAStar mean / max ms | tcod A* mean / max ms | tcod A* / GridAStar "
          "| one tcod dijkstra2d map ms | GridAStar buffers / load ms |")
    print("|---|---|---|---|---|---|---|---|")
    for suite in ("scale-small", "scale-medium", "scale-large"):
        ours, theirs, ours_same, maps, loads, legs = [], [], [], [], [], 0
        sim = C.FireFightSim(load_scenario(suite), 1, "planned")
        t0 = time.perf_counter()
        grid = GridAStar(sim.raster[0])
        first = time.perf_counter() - t0
        for seed in range(args.seeds):
            sim.reset([seed])
            cells = AStarGreedyPolicy.cells(sim, sim.sites[0, :sim.n_bases + sim.n_sources + sim.n_hotspots])
            pairs = [(a, z) for i, a in enumerate(cells) for z in cells[i + 1:]]
            t0 = time.perf_counter()
            grid.load(sim.raster[0])
            loads.append(time.perf_counter() - t0)
            for a, z in pairs:
                t0 = time.perf_counter()
                grid.cost(a, z)
                ours.append(time.perf_counter() - t0)
            legs += len(pairs)
            cost = (sim.raster[0] == 0).astype(np.int8)
            for a, z in pairs[: args.tcod_pairs]:
                t0 = time.perf_counter()
                grid.cost(a, z)
                ours_same.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                finder = tcod.path.Pathfinder(tcod.path.SimpleGraph(cost=cost, cardinal=SIDE, diagonal=DIAG))
                finder.add_root(a)
                finder.resolve(z)
                theirs.append(time.perf_counter() - t0)
            dist = np.full(cost.shape, np.iinfo(np.int32).max, np.int32)
            dist[cells[0]] = 0
            t0 = time.perf_counter()
            tcod.path.dijkstra2d(dist, cost.astype(np.int32), SIDE, DIAG, out=dist)
            maps.append(time.perf_counter() - t0)
        ms = lambda v: f"{1000 * np.mean(v):.3f} / {1000 * np.max(v):.2f}"  # noqa: E731
        side = sim.raster.shape[1]
        print(f"| {suite} | {side} x {side} | {legs} | {ms(ours)} | {ms(theirs)} | "
              f"{np.mean(theirs) / np.mean(ours_same):.0f}x | {1000 * np.mean(maps):.0f} | "
              f"{1000 * first:.1f} / {1000 * np.mean(loads):.2f} |")


if __name__ == "__main__":
    main()
