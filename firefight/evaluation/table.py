"""table.md from rows: mean +- std and median [IQR] per metric and method (paper Table 11 layout).

A suite's containment is the mean of its runs' (docs/assumptions.md, 'Metric definitions'). Failed rows are counted and left out of
the statistics. One timed-out run has J in the thousands, hence the median and IQR beside the mean.
"""

from __future__ import annotations

import numpy as np

TABLE_METRICS = [
    ("mission_time_min", "Mission completion time (min)"),
    ("response_time_min", "Average response time (min)"),
    ("burned_area_km2", "Final burned area (km^2)"),
    ("containment_pct", "Fire containment (%)"),
    ("idle_ratio", "UAV idle ratio"),
    ("effective_drops", "Effective water drops"),
    ("water_dropped_t", "Water dropped (t)"),
    ("fuel_t", "Fuel (t)"),
    ("J_time", "J_time"),
    ("J_fire", "J_fire"),
    ("J_cost", "J_cost"),
    ("J", "Comprehensive cost J"),
    ("separation_conflicts", "Separation conflicts (encounters within D_safe)"),
    ("separation_exposure_s", "Separation exposure (pair-s within D_safe)"),
    ("nofly_entries", "No-fly entries"),
    ("timed_out", "Timed out (share of runs)"),
]


def _fmt(x: float) -> str:
    if not np.isfinite(x):
        return str(x)
    a = abs(x)
    if a != 0 and (a >= 1e5 or a < 1e-3):
        return f"{x:.3g}"
    return f"{x:.2f}"


def summarise(rows: list[dict], metric: str, method: str) -> dict | None:
    vals = np.array([float(r[metric]) for r in rows if r["method"] == method and r["status"] == "ok"])
    if vals.size == 0:
        return None
    q1, med, q3 = np.percentile(vals, [25, 50, 75])
    return {"mean": vals.mean(), "std": vals.std(ddof=1) if vals.size > 1 else 0.0, "median": med,
            "q1": q1, "q3": q3, "n": int(vals.size)}


def render_table(rows: list[dict], title: str) -> str:
    methods = list(dict.fromkeys(r["method"] for r in rows))
    seeds = sorted({r["seed"] for r in rows})
    lines = [f"# {title}", ""]
    lines.append(f"Seeds: {len(seeds)} ({seeds[0]}..{seeds[-1]}). Cells: mean ± std, then median [IQR].")
    modes = {m: sorted({r.get("flight_mode", "?") for r in rows if r["method"] == m and r["status"] == "ok"}) for m in methods}
    failed = {m: sum(r["method"] == m and r["status"] != "ok" for r in rows) for m in methods}
    lines.append("")
    lines.append("| metric | " + " | ".join(methods) + " |")
    lines.append("|---|" + "---|" * len(methods))
    lines.append("| flight | " + " | ".join(", ".join(modes[m]) or "-" for m in methods) + " |")
    lines.append("| failed runs | " + " | ".join(str(failed[m]) for m in methods) + " |")
    for key, label in TABLE_METRICS:
        cells = []
        for m in methods:
            s = summarise(rows, key, m)
            cells.append("-" if s is None else
                         f"{_fmt(s['mean'])} ± {_fmt(s['std'])}<br>{_fmt(s['median'])} [{_fmt(s['q1'])}, {_fmt(s['q3'])}]")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
