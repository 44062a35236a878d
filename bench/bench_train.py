"""Training throughput: env steps/s of whole updates, the collection and update phases apart, and
wall time per update, for a training config (paper sizes: training/configs/hmappo.yaml).

    .venv/bin/python bench/bench_train.py [--config training/configs/hmappo.yaml] [--updates 3]
        [--workers 1,2] [--set FIELD=YAML ...]

Runs `--updates` updates of training/train.py (no validation, no export) into a temporary run
directory, seeded by the config, and prints one line per update and the medians, with the
machine's load average (other jobs share these 2 cores). `--workers 1,2` runs the same config
with each number of training processes, one after the other in this command, and prints the
overall rate of each against the first.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import tempfile
from pathlib import Path


import numpy as np

from firefight.training.config import TrainConfigError, load_config, parse_overrides
from firefight.training.train import train


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", default="training/configs/hmappo.yaml")
    p.add_argument("--updates", type=int, default=3)
    p.add_argument("--workers", type=worker_counts, default=[None],
                   help="comma-separated worker counts to run side by side (default: the config's)")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=YAML")
    args = p.parse_args(argv)
    try:
        override = {"total_updates": args.updates, "validation": {"every_updates": 10**6}, **parse_overrides(args.set)}
        counts = args.workers
        configs = [load_config(args.config, **override, **({"workers": w} if w else {})) for w in counts]
    except TrainConfigError as e:
        p.error(str(e))
    rates = [run(cfg) for cfg in configs]
    if len(rates) > 1:
        print("overall env-steps/s against " + f"{counts[0]} worker(s): " + ", ".join(
            f"{w} workers {r:.0f} ({r / rates[0]:.2f}x)" for w, r in zip(counts, rates)))
    return 0


def worker_counts(text: str) -> list[int]:
    try:
        return [int(w) for w in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--workers {text!r}: expected comma-separated integers, e.g. 1,2") from None


def run(cfg) -> float:
    """Train `cfg` for its updates; print its lines; the median overall env-steps/s."""
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        # the last update validates (train.py always validates its final update): not counted below
        train(cfg, tmp, quiet=True, export=False)
        rows = list(csv.DictReader(open(Path(tmp) / "metrics.csv")))
    steps = cfg.rollout_steps * cfg.num_envs
    print(f"{cfg.name}: suite {cfg.suite}, {cfg.num_envs} envs x {cfg.rollout_steps} steps = {steps} env-steps per "
          f"update, actors {cfg.actors} (hidden {cfg.actor.hidden}), critic hidden {cfg.critic.hidden}, "
          f"{cfg.workers} worker(s) x {cfg.torch_threads} torch threads; load average {load0:.1f} -> {os.getloadavg()[0]:.1f}")
    for r in rows:
        levels = ", ".join(f"{lv} {float(r[f'{lv}_update_s']):.1f} s" for lv in ("cca", "ba", "ua", "flat") if r.get(f"{lv}_update_s"))
        print(f"  update {r['update']}: collect {float(r['collect_s']):.1f} s ({float(r['collect_steps_per_s']):.0f} "
              f"env-steps/s), update {float(r['update_s']):.1f} s ({levels}), overall {float(r['steps_per_s']):.0f} env-steps/s")
    collect = np.median([float(r["collect_s"]) for r in rows])
    update = np.median([float(r["update_s"]) for r in rows])
    print(f"median: {steps / (collect + update):.0f} env-steps/s overall; collection {steps / collect:.0f} env-steps/s "
          f"({collect:.1f} s); update phase {update:.1f} s ({steps / update:.0f} env-steps/s); wall per update "
          f"{collect + update:.1f} s")
    return steps / (collect + update)


if __name__ == "__main__":
    sys.exit(main())
