"""`firefight plot DIR`: the paper's comparison figures from `firefight eval` output.

DIR holds one folder per suite with its rows.csv (bench/run_suites.sh lays it out so), and
optionally latency.json from bench/bench_latency.py (in DIR or DIR/latency). Each figure is drawn
from whatever suites are present:
  fig5_cost.png       static: the weighted J terms per method (median, log axis: a timed-out run's
                      J_fire is in the thousands)
  fig7_dynamic.png    containment per dynamic intensity
  fig9_scale.png      containment per scale
  fig8_latency.png    single-decision latency vs scale, log axis
  fig6_replanning.png replanning time after new hotspots per dynamic suite, log axis
  fig10_radar.png     static cost metrics, each spoke scaled by its largest value
  summary.md          per suite and method: median [IQR] and mean of the headline metrics
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from firefight.evaluation.harness import read_rows

DYNAMIC = ("dynamic-low", "dynamic-medium", "dynamic-high")
SCALE = ("scale-small", "scale-medium", "scale-large")


def _load(root: Path) -> dict:
    suites = {}
    for d in sorted(root.iterdir()):
        if (d / "rows.csv").exists():
            suites[d.name] = [r for r in read_rows(d / "rows.csv") if r["status"] == "ok"]
    return suites


def _methods(suites: dict) -> list[str]:
    seen = []
    for rows in suites.values():
        for r in rows:
            if r["method"] not in seen:
                seen.append(r["method"])
    return seen


def _figure(w=9, h=5):
    fig = Figure(figsize=(w, h), dpi=110)
    FigureCanvasAgg(fig)
    return fig


def _stat(rows, method, key, how=np.mean):
    v = [float(r[key]) for r in rows if r["method"] == method]
    return how(v) if v else np.nan


def _grouped(ax, groups, methods, values, ylabel, title):
    width = 0.8 / max(1, len(methods))
    x = np.arange(len(groups))
    for k, m in enumerate(methods):
        ax.bar(x + (k - (len(methods) - 1) / 2) * width, values[m], width, label=m)
    ax.set_xticks(x, groups)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8, ncols=min(5, len(methods)))
    ax.grid(axis="y", alpha=0.3)


def plot_all(root: str | Path, figures: dict | None = None) -> list[str]:
    """Draw every figure the folder has data for; returns the paths written. If `figures` is a dict,
    each Figure drawn is also put there under its file name (e.g. "fig5_cost.png"), for inspection."""
    root = Path(root)
    suites = _load(root)
    methods = _methods(suites)
    written = []

    def save(fig, name):
        path = root / name
        fig.tight_layout()
        fig.savefig(path)
        written.append(str(path))
        if figures is not None:
            figures[name] = fig

    if "static" in suites:
        rows = suites["static"]
        fig = _figure()
        ax = fig.add_subplot()
        terms = (("J_time", 0.4), ("J_fire", 0.4), ("J_cost", 0.2))
        values = {m: [w * _stat(rows, m, k, np.median) for k, w in terms] for m in methods}
        _grouped(ax, ["0.4 J_time", "0.4 J_fire", "0.2 J_cost"], methods, values,
                 "median over seeds (log)", "Cost decomposition, static benchmark (cf. paper Fig. 5)")
        ax.set_yscale("log")
        save(fig, "fig5_cost.png")

        spokes = (("mission_time_min", "completion time (min)"), ("burned_area_km2", "burned area (km²)"),
                  ("idle_ratio", "idle ratio"), ("J", "comprehensive cost J (median)"))
        vals = {m: [_stat(rows, m, k, np.median if k == "J" else np.mean) for k, _ in spokes] for m in methods}
        top = np.nanmax(np.array(list(vals.values())), axis=0)
        top[top == 0] = 1.0
        fig = _figure(7, 7)
        ax = fig.add_subplot(projection="polar")
        ang = np.linspace(0, 2 * np.pi, len(spokes), endpoint=False)
        for m in methods:
            r = np.array(vals[m]) / top
            ax.plot(np.r_[ang, ang[:1]], np.r_[r, r[:1]], label=m)
            ax.fill(np.r_[ang, ang[:1]], np.r_[r, r[:1]], alpha=0.08)
        ax.set_xticks(ang, [f"{label}\nmax {t:.3g}" for (_, label), t in zip(spokes, top)], fontsize=8)
        ax.set_yticks([0.25, 0.5, 0.75, 1.0])
        ax.set_title("Static cost metrics, each scaled by its largest (lower is better; cf. Fig. 10)", fontsize=10)
        ax.legend(loc="lower right", bbox_to_anchor=(1.25, -0.1), fontsize=8)
        save(fig, "fig10_radar.png")

    for group, name, title in ((DYNAMIC, "fig7_dynamic.png", "Containment per dynamic-event intensity (cf. Fig. 7)"),
                               (SCALE, "fig9_scale.png", "Containment per scenario scale (cf. Fig. 9)")):
        present = [s for s in group if s in suites]
        if not present:
            continue
        fig = _figure()
        ax = fig.add_subplot()
        values = {m: [_stat(suites[s], m, "containment_pct") for s in present] for m in methods}
        _grouped(ax, [s.split("-")[1] for s in present], methods, values, "mean containment (%)", title)
        ax.set_ylim(0, 105)
        save(fig, name)

    lat_path = next((p for p in (root / "latency.json", root / "latency" / "latency.json") if p.exists()), None)
    if lat_path is not None:
        lat = json.loads(lat_path.read_text())
        fig = _figure()
        ax = fig.add_subplot()
        for m in dict.fromkeys(r["method"] for r in lat["scale"]):
            pts = [(SCALE.index(r["suite"]), r["single_decision_ms"]) for r in lat["scale"] if r["method"] == m]
            line, = ax.plot(*zip(*pts), marker="o", label=m)
            paper = [(SCALE.index(r["suite"]), r["paper_ms"]) for r in lat["scale"]
                     if r["method"] == m and r.get("paper_ms") is not None]
            if paper:
                ax.plot(*zip(*paper), marker="x", ls=":", color=line.get_color(), label=f"{m}, paper")
        ax.set_xticks(range(3), [s.split("-")[1] for s in SCALE])
        ax.set_yscale("log")
        ax.set_ylabel("single-decision latency (ms, log)")
        ax.set_title("Single-decision latency vs scale (cf. Fig. 8)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        save(fig, "fig8_latency.png")

        fig = _figure()
        ax = fig.add_subplot()
        labels, data = [], []
        for r in lat["replanning"]:
            if r["replan_ms"]:
                labels.append(f"{r['method']}\n{r['suite'].split('-')[1]}")
                data.append(r["replan_ms"])
        if data:
            ax.boxplot(data, tick_labels=labels)
            ax.set_yscale("log")
            ax.set_ylabel("replanning time after a new hotspot (ms, log)")
            ax.set_title("Replanning computation time (cf. Fig. 6)")
            ax.tick_params(axis="x", labelsize=7)
            ax.grid(axis="y", alpha=0.3, which="both")
            save(fig, "fig6_replanning.png")
    from firefight.evaluation.summary import summary_markdown
    if suites:
        (root / "summary.md").write_text(summary_markdown(root))
        written.append(str(root / "summary.md"))
    return written
