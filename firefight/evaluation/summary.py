"""A compact per-suite summary of `firefight eval` folders (the tables of docs/RESULTS.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from firefight.evaluation.calibrate import bootstrap
from firefight.evaluation.harness import read_rows

SUMMARY_METRICS = (("mission_time_min", "completion (min)"), ("containment_pct", "containment (%)"),
                   ("J", "J"), ("effective_drops", "effective drops"), ("fuel_t", "fuel (t)"),
                   ("separation_conflicts", "sep. conflicts"), ("separation_exposure_s", "sep. exposure (s)"),
                   ("nofly_entries", "no-fly entries"),
                   ("timed_out", "timed out"))


def _cell(v: np.ndarray, key: str) -> str:
    if v.size == 0:
        return "-"
    if key == "timed_out":
        return f"{int(v.sum())}/{v.size}"
    med, q1, q3 = np.median(v), *np.percentile(v, [25, 75])
    big = max(abs(med), abs(q3)) >= 1e4
    f = (lambda x: f"{x:.3g}") if big else (lambda x: f"{x:.1f}")
    if key == "J":  # a timed-out run's J is in the thousands: the mean says little
        return f"{f(med)} [{f(q1)}, {f(q3)}]"
    mean, _, lo, hi = bootstrap(v, "mean")
    return f"{f(med)} [{f(q1)}, {f(q3)}]; mean {f(mean)} ({f(lo)}-{f(hi)})"


def summary_markdown(root: str | Path) -> str:
    root = Path(root)
    out = []
    for d in sorted(p for p in root.iterdir() if (p / "rows.csv").exists()):
        rows = [r for r in read_rows(d / "rows.csv") if r["status"] == "ok"]
        methods = list(dict.fromkeys(r["method"] for r in rows))
        seeds = sorted({r["seed"] for r in rows})
        out.append(f"### {d.name} ({len(seeds)} seeds, {seeds[0]}..{seeds[-1]}; median [IQR]; mean (bootstrap 95 % CI))\n")
        out.append("| method | flight | " + " | ".join(label for _, label in SUMMARY_METRICS) + " |")
        out.append("|---|---|" + "---|" * len(SUMMARY_METRICS))
        for m in methods:
            mine = [r for r in rows if r["method"] == m]
            cells = [_cell(np.array([float(r[k]) for r in mine]), k) for k, _ in SUMMARY_METRICS]
            out.append(f"| {m} | {mine[0]['flight_mode']} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)
