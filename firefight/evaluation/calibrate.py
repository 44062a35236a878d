"""`firefight calibrate`: the simulator's assumed parts against the paper's own reported numbers.

For every figure the paper reports (docs/assumptions.md, 'Reference figures from the paper's text')
the table gives the paper's value, ours with a bootstrap 95 % interval over runs, the pass band and
the verdict. A row passes when |ours - paper| <= 2 sqrt(SE_ours^2 + SE_paper^2) (one-sided rows:
ours on the right side of paper -/+ that band). SE_ours is the bootstrap standard error over runs;
SE_paper is sqrt(p (1 - p) / 50) for a containment share (a run's containment is nearly bimodal),
the paper's sd / sqrt(50) where it gives an sd, else ours; one-sided targets ("at most", "at
least") are judged on the estimate alone. Rows whose figure belongs to a method we
do not have (a learned one) show the best rule method and a physical bound beside it, so a reader
sees whether the figure is attainable here; such rows, and the rows the issue asks to diagnose, are
reported, not judged.

    firefight calibrate --seeds 20000-20049 --out out/calib-choices   # choosing readings
    firefight calibrate --runs 50 --out out/calibration --doc docs/calibration.md   # reporting

The physical bounds (`layout_bounds`) are lower bounds on time from planned-flight distances alone:
every UAV leaves its base at t = 0, its first drop needs base -> source -> hotspot plus a full
scoop, each later drop at least one shortest hotspot -> source -> hotspot cycle plus a scoop; no
fuel stops, no queueing, no spread. The k-th drop of the fleet can come no earlier than the k-th
smallest of those times.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from firefight.evaluation.harness import evaluate, write_rows
from firefight.evaluation.methods import METHODS
from sim_node import core as C
from sim_node.scenario import SUITES, load_scenario

RULE_METHODS = ("reference", "scripted", "greedy", "astar_greedy", "ga", "ga_reduced", "optimizer")
DEFAULT_METHODS = ("reference", "scripted", "greedy", "astar_greedy")  # `--methods` adds others
N_PAPER = 50          # the paper's runs per suite
BOOTSTRAP = 2000      # resamples for SE_ours and the 95 % interval
DEMO = {"first_drops": 10, "first_min": 10.3, "all_drops": 26, "all_min": 19.7}  # paper §5.4


@dataclass
class Row:
    suite: str
    figure: str           # what the paper reports
    method: str           # whose figure ours is
    paper: float
    paper_se: float | None
    ours: np.ndarray      # per-run values (the statistic is their mean unless `stat` says otherwise)
    stat: str = "mean"    # "mean" | "median" | "share"
    kind: str = "equal"   # "equal" | "at_most" | "at_least" | "report"
    note: str = ""


def bootstrap(values: np.ndarray, stat: str, seed: int = 0) -> tuple[float, float, float, float]:
    """(statistic, SE, 2.5 %, 97.5 %) over runs."""
    f = np.median if stat == "median" else np.mean
    est = float(f(values))
    if values.size < 2:
        return est, 0.0, est, est
    gen = np.random.default_rng(seed)
    draws = f(values[gen.integers(0, values.size, size=(BOOTSTRAP, values.size))], axis=1)
    lo, hi = np.percentile(draws, [2.5, 97.5])
    return est, float(draws.std(ddof=1)), float(lo), float(hi)


def verdict(ours: float, se_ours: float, paper: float, se_paper: float, kind: str) -> tuple[str, float]:
    """('pass' | 'miss' | 'report', band). Two-sided rows: |ours - paper| <= band, band =
    2 sqrt(SE_o^2 + SE_p^2). One-sided rows are the issue's inequalities ("at most", "at least
    half"), judged on the estimate itself: a wide interval must not pass a bound it misses."""
    band = 2.0 * math.sqrt(se_ours ** 2 + se_paper ** 2)
    if kind == "report":
        return "report", band
    if kind == "at_most":
        return ("pass" if ours <= paper else "miss"), band
    if kind == "at_least":
        return ("pass" if ours >= paper else "miss"), band
    return ("pass" if abs(ours - paper) <= band else "miss"), band


def share_se(p_pct: float) -> float:
    """SE of a containment share in percent over the paper's 50 runs."""
    p = p_pct / 100.0
    return 100.0 * math.sqrt(p * (1.0 - p) / N_PAPER)


# --------------------------------------------------------------------- physical bounds
def layout_bounds(scenario, seed: int, speeds=(500.0,)) -> dict:
    """Planned-flight lower bounds for one layout (see the module docstring), per cruise speed:
    the time of the fleet's 10th and 26th drop (the paper's demo counts), and the share of the
    initial intensity on hotspots some base can reach within one sortie's range."""
    sim = C.FireFightSim(scenario, 1)
    sim.reset([seed])
    return simulator_bounds(sim, speeds)


def simulator_bounds(sim: C.FireFightSim, speeds=(500.0,)) -> dict:
    """layout_bounds for environment 0 of a simulator just reset (planned site distances)."""
    scenario = sim.scenario
    seed = int(sim.ei[0, C.SEED])
    u = scenario.uav
    nb, ns = sim.n_bases, sim.n_sources
    hot = np.flatnonzero(sim.hi[0, :, C.PRESENT])
    d = sim.site_dist[0]
    usable = sim.sf[0, :, 2] >= scenario.water.quality_threshold
    src = nb + np.flatnonzero(usable)
    hs = nb + ns + hot
    scoop_min = u.water_capacity_kg / u.scoop_rate_kg_s / 60.0
    cycle_km = 2.0 * d[np.ix_(src, hs)].min()  # hotspot -> source -> hotspot, at best
    out = {"seed": seed}
    for v in speeds:
        per_min = v / 60.0
        times = []
        for i in range(sim.n_uav):
            h = sim.home[i]
            first = (d[h, src][:, None] + d[np.ix_(src, hs)]).min() / per_min + scoop_min
            times += [first + n * (cycle_km / per_min + scoop_min) for n in range(DEMO["all_drops"])]
        times = np.sort(times)
        out[f"t{DEMO['first_drops']}_min@{v:g}"] = float(times[DEMO["first_drops"] - 1])
        out[f"t{DEMO['all_drops']}_min@{v:g}"] = float(times[DEMO["all_drops"] - 1])
    reach_km = (u.fuel_capacity_kg - u.fuel_reserve_kg) / u.fuel_per_km_kg
    sortie = (d[:nb, src][:, :, None] + d[np.ix_(src, hs)][None] + d[hs, :nb].T[:, None, :]).min(axis=(0, 1))
    intensity = sim.hf[0, hot, C.INTENSITY]
    out["reachable_intensity_share"] = float(intensity[sortie <= reach_km].sum() / intensity.sum())
    # Greedy's water choice, "the nearest available water source relative to the UAV's current
    # position", from its base: is that sortie within range from some base?
    near = src[d[:nb, src].argmin(axis=1)]
    greedy = (d[np.arange(nb), near][:, None] + d[np.ix_(near, hs)] + d[hs, :nb].T).min(axis=0)
    out["nearest_source_reachable_share"] = float(intensity[greedy <= reach_km].sum() / intensity.sum())
    return out


def demo_attainable(bounds: list[dict], speed: float) -> np.ndarray:
    """Per layout: are both demo counts attainable by the bound at this speed?"""
    return np.array([b[f"t{DEMO['first_drops']}_min@{speed:g}"] <= DEMO["first_min"]
                     and b[f"t{DEMO['all_drops']}_min@{speed:g}"] <= DEMO["all_min"] for b in bounds], float)


# --------------------------------------------------------------------- the rows
def _values(rows, method, metric):
    return np.array([float(r[metric]) for r in rows if r["method"] == method and r["status"] == "ok"])


def _best_rule(rows, metric, lower_is_better=True):
    """The rule method with the best median of `metric`, and its per-run values."""
    best = None
    for m in dict.fromkeys(r["method"] for r in rows):
        if m not in RULE_METHODS:
            continue
        v = _values(rows, m, metric)
        if v.size == 0:
            continue
        key = np.median(v) if lower_is_better else -np.median(v)
        if best is None or key < best[0]:
            best = (key, m, v)
    return (None, np.array([])) if best is None else (best[1], best[2])


def paper_rows(results: dict, bounds: dict, speed: float) -> list[Row]:
    """Every figure of docs/assumptions.md, 'Reference figures from the paper's text', that a
    suite we ran can speak to."""
    out: list[Row] = []
    r = results.get

    def have(suite, method):
        return suite in results and _values(results[suite], method, "J").size > 0

    def ran(suite, method):  # the paper's GA rows take the reduced GA where only that ran (CI, --runs 2)
        if method == "ga" and not have(suite, "ga") and have(suite, "ga_reduced"):
            return "ga_reduced"
        return method if have(suite, method) else None

    if "static" in results:
        out.append(Row("static", f"demo: {DEMO['first_drops']} drops by {DEMO['first_min']} min and "
                       f"{DEMO['all_drops']} by {DEMO['all_min']} min attainable (planned-flight bound, "
                       f"{speed:g} km/h), share of layouts", "bound", 50.0, 0.0,
                       100.0 * demo_attainable(bounds["static"], speed), kind="at_least"))
        m, v = _best_rule(r("static"), "J")
        if m:
            out.append(Row("static", "best rule method's median J at most Flat MAPPO's (A2) 22.35", m, 22.35, 0.0,
                           v, stat="median", kind="at_most"))
            out.append(Row("static", "H-MAPPO-LSTM J (A1) 13.84: best rule method beside it", m, 13.84, 0.0, v,
                           stat="median", kind="report"))
            out.append(Row("static", "A2 (Flat MAPPO) completion 28.33 min: best rule method beside it", m, 28.33,
                           0.0, _values(r("static"), m, "mission_time_min"), stat="median", kind="report"))
    for suite, method, paper, kind in (("dynamic-high", "greedy", 52.0, "equal"),
                                       ("dynamic-high", "astar_greedy", 48.0, "equal"),
                                       ("dynamic-medium", "astar_greedy", 7.0, "report"),
                                       ("dynamic-high", "ga", 2.0, "report"),
                                       ("scale-medium", "ga", 83.99, "report"),
                                       ("scale-large", "greedy", 0.0, "report"),
                                       ("scale-large", "astar_greedy", 0.0, "report"),
                                       ("scale-large", "ga", 0.0, "report"),
                                       # "close to 100 %" (text): the paper's H-MAPPO-LSTM figures there
                                       ("scale-small", "greedy", 99.96, "equal"),
                                       ("scale-small", "astar_greedy", 99.96, "equal"),
                                       ("scale-medium", "greedy", 99.97, "equal"),
                                       ("scale-medium", "astar_greedy", 99.97, "equal")):
        if method := ran(suite, method):
            label = "close to 100 %" if suite in ("scale-small", "scale-medium") else f"{paper:g} %"
            out.append(Row(suite, f"{method} containment {label}", method, paper, share_se(paper),
                           _values(results[suite], method, "containment_pct"), kind=kind))
    for suite, method, paper, kind in (("dynamic-low", "astar_greedy", 62.0, "equal"),
                                       ("dynamic-high", "astar_greedy", 283.8, "equal"),
                                       ("dynamic-low", "ga", 69.1, "report"),
                                       ("dynamic-high", "ga", 491.6, "report")):
        if method := ran(suite, method):
            out.append(Row(suite, f"{method} mean completion {paper:g} min", method, paper, None,
                           _values(results[suite], method, "mission_time_min"), kind=kind))
    for suite, paper, sd in (("dynamic-low", 23.1, None), ("dynamic-medium", 23.5, None), ("dynamic-high", 88.7, 153.9)):
        if suite in results:
            m, v = _best_rule(r(suite), "mission_time_min")
            if m:
                out.append(Row(suite, f"H-MAPPO-LSTM mean completion {paper:g} min: best rule method beside it", m,
                               paper, None if sd is None else sd / math.sqrt(N_PAPER), v, kind="report"))
    for suite, paper in (("dynamic-low", 100.0), ("dynamic-medium", 100.0), ("dynamic-high", 88.0),
                         ("scale-small", 99.96), ("scale-medium", 99.97), ("scale-large", 81.96)):
        if suite in results:
            m, v = _best_rule(r(suite), "containment_pct", lower_is_better=False)
            if m:
                out.append(Row(suite, f"H-MAPPO-LSTM containment {paper:g} %: best rule method beside it", m, paper,
                               share_se(paper), v, kind="report"))
            if suite in bounds:
                out.append(Row(suite, f"H-MAPPO-LSTM containment {paper:g} %: bound (intensity on hotspots "
                               f"within one sortie's range)", "bound", paper, share_se(paper),
                               100.0 * np.array([b["reachable_intensity_share"] for b in bounds[suite]]),
                               kind="report"))
    if "scale-large" in bounds:
        out.append(Row("scale-large", "Greedy / A*+Greedy 0 %: intensity within range of a sortie by way of the "
                       "source nearest the base (Greedy's water choice from base)", "bound", 0.0, 0.0,
                       100.0 * np.array([b["nearest_source_reachable_share"] for b in bounds["scale-large"]]),
                       kind="report"))
    return out


def render(rows: list[Row], seeds: list[int], title: str, extra: str = "") -> str:
    lines = [f"# {title}", "",
             "Made by `bash bench/run_calibration.sh` (readings: docs/assumptions.md, 'Calibration readings'). "
             f"Seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} per suite). Ours: the statistic over runs with its "
             "bootstrap 95 % interval. Band: 2 sqrt(SE_ours^2 + SE_paper^2). Verdict: pass / miss for the "
             "targets, report for rows shown for diagnosis (firefight/evaluation/calibrate.py).", "",
             "| suite | figure | method | paper | ours [95 % CI] | band | verdict |", "|---|---|---|---|---|---|---|"]
    for row in rows:
        est, se, lo, hi = bootstrap(row.ours, row.stat)
        se_p = se if row.paper_se is None else row.paper_se
        v, band = verdict(est, se, row.paper, se_p, row.kind)
        side = {"at_most": "<= ", "at_least": ">= "}.get(row.kind, "")
        lines.append(f"| {row.suite} | {row.figure} | {row.method} | {side}{row.paper:g} | "
                     f"{row.stat} {est:.2f} [{lo:.2f}, {hi:.2f}] | {band:.2f} | {v} |")
    return "\n".join(lines) + "\n" + extra


def calibrate(seeds: list[int], out: Path, suites=SUITES, methods=None, workers=None, scenario_dir=None,
              progress=True) -> tuple[list[Row], dict, dict]:
    """Run every method that exists on every suite; rows, results and bounds. `scenario_dir` holds
    one `<suite>.yaml` per suite to use instead of the shipped one (a reading under test)."""
    methods = methods or list(DEFAULT_METHODS)
    results, bounds = {}, {}
    for suite in suites:
        path = None if scenario_dir is None else str(Path(scenario_dir) / f"{suite}.yaml")
        rows = evaluate(methods, seeds, suite=None if path else suite, scenario_path=path, workers=workers,
                        progress=progress)
        (out / suite).mkdir(parents=True, exist_ok=True)
        write_rows(rows, out / suite / "rows.csv")
        results[suite] = rows
        sc = load_scenario(path=path) if path else load_scenario(suite)
        bounds[suite] = [layout_bounds(sc, s, speeds=SPEEDS) for s in seeds]
        (out / suite / "bounds.json").write_text(json.dumps(bounds[suite], indent=1))
    return results, bounds


SPEEDS = (300.0, 350.0, 400.0, 450.0, 500.0)


def speed_table(bounds: list[dict]) -> str:
    """How the demo's attainability by the bound depends on the cruise speed (the speed is no text figure)."""
    lines = ["| cruise speed (km/h) | layouts where the demo is attainable by the bound |", "|---|---|"]
    for v in SPEEDS:
        lines.append(f"| {v:g} | {100 * demo_attainable(bounds, v).mean():.0f} % |")
    return "\n".join(lines) + "\n"


def timeouts_table(results: dict) -> str:
    """Timed-out runs per suite and method: every timed-out run's completion is the step limit."""
    methods = list(dict.fromkeys(r["method"] for rows in results.values() for r in rows))
    lines = ["| suite | " + " | ".join(methods) + " |", "|---|" + "---|" * len(methods)]
    for suite, rows in results.items():
        cells = []
        for m in methods:
            v = _values(rows, m, "timed_out")
            cells.append(f"{int(v.sum())}/{v.size}" if v.size else "-")
        lines.append(f"| {suite} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
