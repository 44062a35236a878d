"""Separation conflicts before and after the deconfliction rules, with where they happen.

    python bench/bench_separation.py [--suite static] [--seeds 0-9] [--methods scripted,greedy,reference]

"before" runs the same code with the rules off (`safety.takeoffs_per_base_per_step: 0`,
`safety.slot_spacing_km: 0`: every UAV takes off at once and scoops, holds and drops at the site
point itself, as before the rules existed); "after" runs the suite as shipped. Both are counted the
same way (docs/simulator.md, 'Separation'): an encounter is a pair of airborne UAVs coming within
D_safe along their straight pieces of flight, counted once however many steps it lasts; exposure is
the pair-seconds spent within D_safe. `pair-steps` is the old count (airborne pairs within D_safe
at the end of a step, once per pair per step) for comparison.

Where an encounter begins (the midpoint of the two UAVs) names its place: within `--near-km` of a
water source, of a hotspot present at the time, of a base, or else en route. The status pairs of
the two UAVs at the step it began say what they were doing.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from concurrent.futures import ProcessPoolExecutor

import msgspec
import numpy as np

from sim_node import core as C
from sim_node.scenario import load_scenario

PLACES = ("source", "hotspot", "base", "en route")
RULES_OFF = {"takeoffs_per_base_per_step": 0, "slot_spacing_km": 0.0}


def scenario_for(suite: str, rules: str):
    sc = load_scenario(suite)
    if rules == "before":
        sc = msgspec.structs.replace(sc, safety=msgspec.structs.replace(sc.safety, **RULES_OFF))
    return sc


class Recorder:
    """Reads the separation counter's per-step outputs of environment 0 after every step."""

    def __init__(self, near_km: float):
        self.near_km = near_km
        self.place_count = Counter()
        self.place_exposure = Counter()
        self.place_min = {}
        self.statuses = Counter()
        self.pair_steps = 0
        self.ongoing: dict = {}  # pair -> place of the encounter it is in
        self.straight = None     # share of source-hotspot pairs joined by a clear straight line

    def place(self, sim, x, y) -> str:
        b = 0
        nb, ns = sim.n_bases, sim.n_sources
        sites = sim.sites[b]
        present = np.flatnonzero(sim.hi[b, :, C.PRESENT])
        for name, pts in (("source", sites[nb:nb + ns]), ("hotspot", sites[nb + ns + present]),
                          ("base", sites[:nb])):
            if len(pts) and np.hypot(pts[:, 0] - x, pts[:, 1] - y).min() <= self.near_km:
                return name
        return "en route"

    def __call__(self, sim) -> None:
        if self.straight is None:
            nb, ns, nh = sim.n_bases, sim.n_sources, sim.n_hotspots
            self.straight = float(sim.site_clear[0, nb:nb + ns, nb + ns:nb + ns + nh].mean())
        sep, ui, uf = sim.sep, sim.ui[0], sim.uf[0]
        n = sim.n_uav
        air = ui[:, C.AT_BASE] == 0
        d_safe = sim.scenario.safety.separation_km
        for i in range(n):
            for j in range(i + 1, n):
                if air[i] and air[j] and np.hypot(*(uf[i, :2] - uf[j, :2])) < d_safe:
                    self.pair_steps += 1
                new = int(sep.pair_new[0, i, j])
                if new:
                    place = self.place(sim, *sep.pair_xy[0, i, j])
                    self.place_count[place] += new
                    self.statuses[tuple(sorted((C.STATUS_NAMES[ui[i, C.STATUS]],
                                                C.STATUS_NAMES[ui[j, C.STATUS]])))] += new
                    self.ongoing[(i, j)] = place
                place = self.ongoing.get((i, j))
                if place is not None:
                    self.place_exposure[place] += float(sep.pair_exp[0, i, j])
                    if np.isfinite(sep.pair_min[0, i, j]):
                        self.place_min[place] = min(self.place_min.get(place, np.inf), float(sep.pair_min[0, i, j]))
                if not sep.pair_in[0, i, j]:
                    self.ongoing.pop((i, j), None)


_recorder: list = [None]


def _install() -> None:
    """Record after every step of a real simulator (agents' views never step)."""
    step = C.FireFightSim.step

    def recorded(self, commands):
        step(self, commands)
        if _recorder[0] is not None:
            _recorder[0](self)

    C.FireFightSim.step = recorded


def run_one(task) -> dict:
    suite, method, rules, seed, near_km = task
    from firefight.evaluation.methods import make_method
    if C.FireFightSim.step.__name__ != "recorded":
        _install()
    rec = _recorder[0] = Recorder(near_km)
    m = make_method(method, scenario_for(suite, rules)).run(seed).metrics
    _recorder[0] = None
    return {"method": method, "rules": rules, "seed": seed, "conflicts": m["separation_conflicts"],
            "exposure_s": m["separation_exposure_s"], "min_km": m["separation_min_km"],
            "nofly": m["nofly_entries"], "time_min": m["mission_time_min"], "J": m["J"],
            "pair_steps": rec.pair_steps, "place_count": dict(rec.place_count),
            "place_exposure": dict(rec.place_exposure), "place_min": rec.place_min,
            "statuses": dict(rec.statuses), "straight": rec.straight}


def _seeds(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--suite", default="static")
    ap.add_argument("--seeds", default="0-9", help="a range, e.g. 0-9")
    ap.add_argument("--methods", default="scripted,greedy,reference")
    ap.add_argument("--near-km", type=float, default=3.0, help="an encounter this close to a site is at it")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    methods = args.methods.split(",")
    seeds = _seeds(args.seeds)
    tasks = [(args.suite, m, r, s, args.near_km) for m in methods for r in ("before", "after") for s in seeds]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(run_one, tasks))
    print(f"suite {args.suite}, seeds {seeds[0]}-{seeds[-1]}; sums over the seeds (median per episode); "
          f"places within {args.near_km:g} km of a site\n")
    print("| method | rules | conflicts | exposure (s) | closest (km) | pair-steps (old count) | no-fly entries "
          "| " + " | ".join(f"{p}: n / s" for p in PLACES) + " | completion (min, median) | J (median) |")
    print("|---|---|---:|---:|---:|---:|---:|" + "---:|" * len(PLACES) + "---:|---:|")
    statuses = {}
    for m in methods:
        for r in ("before", "after"):
            mine = [x for x in rows if x["method"] == m and x["rules"] == r]
            col = lambda k: np.array([x[k] for x in mine], float)  # noqa: E731
            mins = [x["min_km"] for x in mine if x["min_km"] is not None]
            cells = []
            for p in PLACES:
                n = sum(x["place_count"].get(p, 0) for x in mine)
                e = sum(x["place_exposure"].get(p, 0.0) for x in mine)
                cells.append(f"{n} / {e:.0f}")
            print(f"| {m} | {r} | {col('conflicts').sum():.0f} ({np.median(col('conflicts')):.0f}) "
                  f"| {col('exposure_s').sum():.0f} ({np.median(col('exposure_s')):.0f}) "
                  f"| {min(mins) if mins else '-':{'.2f' if mins else ''}} "
                  f"| {col('pair_steps').sum():.0f} | {col('nofly').sum():.0f} | " + " | ".join(cells)
                  + f" | {np.median(col('time_min')):.1f} | {np.median(col('J')):.2f} |")
            statuses[(m, r)] = sum((Counter(x["statuses"]) for x in mine), Counter())
    straight = [x["straight"] for x in rows if x["straight"] is not None]
    print(f"\nSource-hotspot pairs joined by a clear straight line (the rest bend around no-fly zones): "
          f"{100 * np.mean(straight):.0f} %")
    print("\nWhat the two UAVs were doing when an encounter began (after; most frequent first):\n")
    for m in methods:
        top = statuses[(m, "after")].most_common(6)
        print(f"- {m}: " + ("; ".join(f"{a} + {b}: {n}" for (a, b), n in top) or "none"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
