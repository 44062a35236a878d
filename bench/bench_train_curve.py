"""A run's validation curve from its metrics.csv, as a markdown table (docs/training.md).

    .venv/bin/python bench/bench_train_curve.py RUN_DIR [RUN_DIR ...]

One row per validated update: wall minutes, env steps, validation J (median, mean), median
completion time, mean containment, and the training episodes' mean J of that update.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path


def main(argv=None) -> int:
    runs = (argv if argv is not None else sys.argv[1:])
    if not runs:
        print(__doc__, file=sys.stderr)
        return 2
    for run in runs:
        rows = list(csv.DictReader(open(Path(run) / "metrics.csv")))
        print(f"\n{run}: {len(rows)} updates, {float(rows[-1]['env_steps']):.0f} env steps, "
              f"{float(rows[-1]['wall_s']) / 60:.1f} min")
        print("| update | wall (min) | env steps | val J median | val J mean | completion median (min) | containment mean (%) | train J mean |")
        print("|---|---|---|---|---|---|---|---|")
        for r in rows:
            if r.get("val_J_median", "") == "":
                continue
            print(f"| {r['update']} | {float(r['wall_s']) / 60:.1f} | {float(r['env_steps']):.0f} | "
                  f"{float(r['val_J_median']):.1f} | {float(r['val_J_mean']):.1f} | "
                  f"{float(r['val_completion_min_median']):.1f} | {float(r['val_containment_mean']):.1f} | "
                  f"{float(r['train_J_mean']):.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
