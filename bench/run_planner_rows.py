"""The GA's and the optimiser's rows of docs/RESULTS.md: resumable, one episode per file.

    python bench/run_planner_rows.py [--suites static,dynamic-high] [--methods ga,optimizer]
                                     [--runs 50] [--workers 2] [--out out/planners]
                                     [--results docs/RESULTS.md]

Each (suite, method, seed) episode runs exactly as `firefight eval` runs it (firefight/evaluation/harness.py)
and is written to OUT/SUITE/episodes/METHOD_SEED.json as it finishes; a second call skips the
episodes already on disk, so an interrupted run resumes where it stopped. At the end every suite's
rows go to OUT/SUITE/rows.csv and table.md (the `firefight eval` layout, so `firefight plot OUT`
works), and the summary (means with bootstrap 95 % intervals, medians, the paper's GA figures
beside ours, the commit it ran at) replaces the block between the planner markers in --results.
A GA episode on dynamic-high reruns the GA up to 500 times (~0.5 s each on the development machine).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from firefight.evaluation.harness import run_one, write_rows
from firefight.evaluation.table import render_table

BEGIN, END = "<!-- planner rows: begin (bench/run_planner_rows.py) -->", "<!-- planner rows: end -->"
# The paper's GA figures (its text, §5.5-5.6; docs/assumptions.md, 'Reference figures'): completion
# mean (min) and containment (%) where it gives them.
PAPER_GA = {"dynamic-low": {"completion": 69.1}, "dynamic-high": {"completion": 491.6, "containment": 2.0},
            "scale-medium": {"containment": 83.99}, "scale-large": {"containment": 0.0}}
BOOTSTRAP = 2000


def commit() -> str:
    root = Path(__file__).resolve().parent.parent
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root, capture_output=True,
                           text=True).stdout.strip()
    return head + (" (with uncommitted changes)" if dirty else "")


def mean_ci(x) -> str:
    x = np.asarray(x, float)
    boot = np.random.default_rng(0).choice(x, (BOOTSTRAP, len(x))).mean(axis=1)
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return f"{x.mean():.1f} [{lo:.1f}, {hi:.1f}]"


def median_iqr(x, fmt="{:.3g}") -> str:
    q1, med, q3 = np.percentile(np.asarray(x, float), [25, 50, 75])
    return f"{fmt.format(med)} [{fmt.format(q1)}, {fmt.format(q3)}]"


def summary(rows_by_suite: dict, runs: int) -> str:
    lines = [BEGIN, f"Made at commit {commit()} by `python bench/run_planner_rows.py --runs {runs}` on the "
             f"2-core development machine. Means with bootstrap 95 % intervals; medians with IQR.", ""]
    for suite, rows in rows_by_suite.items():
        lines += [f"**{suite}** (seeds 0..{runs - 1})", "",
                  "| method | flight | runs | completion (min), mean [95% CI] | containment (%), mean [95% CI] | "
                  "J, median [IQR] | timed out | paper's GA |",
                  "|---|---|---|---|---|---|---|---|"]
        for method in dict.fromkeys(r["method"] for r in rows):
            ok = [r for r in rows if r["method"] == method and r["status"] == "ok"]
            if not ok:
                continue
            paper = PAPER_GA.get(suite, {}) if method.startswith("ga") else {}
            paper_cell = ", ".join(f"{k} {v}" for k, v in paper.items()) or "-"
            lines.append(f"| {method} | {ok[0]['flight_mode']} | {len(ok)} | "
                         f"{mean_ci([r['mission_time_min'] for r in ok])} | "
                         f"{mean_ci([r['containment_pct'] for r in ok])} | {median_iqr([r['J'] for r in ok])} | "
                         f"{sum(bool(r['timed_out']) for r in ok)}/{len(ok)} | {paper_cell} |")
        lines.append("")
    lines.append(END)
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--suites", default="static,dynamic-high")
    ap.add_argument("--methods", default="ga,optimizer")
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default="out/planners")
    ap.add_argument("--results", default=None, help="replace the planner block of this markdown file")
    args = ap.parse_args()
    out = Path(args.out)
    suites, methods = args.suites.split(","), args.methods.split(",")
    todo = []
    for suite in suites:
        (out / suite / "episodes").mkdir(parents=True, exist_ok=True)
        for method in methods:
            for seed in range(args.runs):
                if not (out / suite / "episodes" / f"{method}_{seed}.json").exists():
                    todo.append(((suite, None), method, seed))
    print(f"{len(todo)} episodes to run ({sum(len(methods) * args.runs for _ in suites) - len(todo)} already done)")
    with ProcessPoolExecutor(args.workers) as pool:
        for row in pool.map(run_one, todo, chunksize=1):
            path = out / row["suite"] / "episodes" / f"{row['method']}_{row['seed']}.json"
            path.write_text(json.dumps(row))
            print(f"{row['suite']} {row['method']} seed {row['seed']}: {row['status']} "
                  f"J {row.get('J', float('nan')):.4g} in {row['wall_s']:.0f} s", flush=True)
    rows_by_suite = {}
    for suite in suites:
        rows = [json.loads((out / suite / "episodes" / f"{m}_{s}.json").read_text())
                for m in methods for s in range(args.runs)]
        write_rows(rows, out / suite / "rows.csv")
        (out / suite / "table.md").write_text(render_table(rows, f"{suite}: {', '.join(methods)}"))
        rows_by_suite[suite] = rows
    text = summary(rows_by_suite, args.runs)
    (out / "planners.md").write_text(text + "\n")
    print(text)
    if args.results:
        doc = Path(args.results).read_text()
        if BEGIN in doc and END in doc:
            doc = doc[:doc.index(BEGIN)] + text + doc[doc.index(END) + len(END):]
        else:
            doc = doc.rstrip("\n") + "\n\n" + text + "\n"
        Path(args.results).write_text(doc)
        print(f"updated {args.results}")


if __name__ == "__main__":
    main()
