"""The ROS 2 graph's figures: per-tick latency (world state published -> every UAV's command received
by the simulator) median and p99, the wall time of a full static episode in lockstep, start-up (every
node matched) apart, and memory per node; one process per node and composed, with exported
TorchScript policies (randomly initialised, `training/export.py --random`, argmax) and with the
scripted hierarchy.

    .venv/bin/python bench/bench_graph.py [--seed 0] [--runs 1] [--policy DIR] [--out out/bench_graph.json]

Goals (2 cores): tick median <= 20 ms and p99 <= 100 ms one-process-per-node with TorchScript
policies; a full static episode <= 60 s in lockstep. The machine's load average is printed with
the figures: other work on the same cores shows in them.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "ros2_ws"))

from firefight_ros.graph import Graph, GraphConfig  # noqa: E402

CONFIGS = [  # (label, policy kind, composed)
    ("TorchScript, one process per node", "torchscript", False),
    ("TorchScript, composed", "torchscript", True),
    ("scripted, one process per node", "scripted", False),
    ("scripted, composed", "scripted", True),
]


def run(policy: str, composed: bool, seed: int, domain_id: int) -> dict:
    graph = Graph(GraphConfig(suite="static", seed=seed, policy=policy, composed=composed, domain_id=domain_id,
                              lockstep_timeout_s=30.0))
    t0 = time.monotonic()
    graph.start()
    try:
        result = graph.wait(900)
    finally:
        graph.stop()
        graph.cleanup()
    result["graph"]["launch_to_end_s"] = time.monotonic() - t0
    return result


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--runs", type=int, default=1, help="repeats of each configuration")
    p.add_argument("--policy", help="a policy folder (default: a random one exported with seed 0)")
    p.add_argument("--only", help="comma-separated config numbers (1-4) to run")
    p.add_argument("--out", default="out/bench_graph.json")
    args = p.parse_args(argv)
    policy = args.policy
    if policy is None:
        from training.export import export_random
        policy = tempfile.mkdtemp(prefix="bench-policy-")
        export_random(policy, "static", seed=0)
    rows = []
    chosen = [CONFIGS[int(k) - 1] for k in args.only.split(",")] if args.only else CONFIGS
    for label, kind, composed in chosen:
        for r in range(args.runs):
            load = os.getloadavg()[0]
            res = run(policy if kind == "torchscript" else "scripted", composed, args.seed, 60 + len(rows))
            g, m = res["graph"], res["metrics"]
            rss = g["rss_mb"]
            agents = [v for k, v in rss.items() if k != "container"]
            row = {"config": label, "run": r, "steps": m["steps"], "J": m["J"],
                   "tick_median_ms": g["tick_latency_ms_median"], "tick_p99_ms": g["tick_latency_ms_p99"],
                   "episode_wall_s": g["episode_wall_s"], "startup_s": g["startup_s"], "warmup_s": g["warmup_s"],
                   "timeouts": g["lockstep_timeouts"], "sim_peak_rss_mb": g["peak_rss_mb"],
                   "agent_rss_mb_median": sorted(agents)[len(agents) // 2] if agents else None,
                   "rss_mb_total": g["rss_mb_total"] + (g["peak_rss_mb"] if not composed else 0),
                   "load_avg_1min_before": load}
            rows.append(row)
            print(f"{label} (run {r}): {m['steps']} steps, tick median {row['tick_median_ms']:.1f} ms, p99 "
                  f"{row['tick_p99_ms']:.1f} ms, episode {row['episode_wall_s']:.1f} s, start-up "
                  f"{row['startup_s']:.1f} s, timeouts {row['timeouts']}, memory: sim {row['sim_peak_rss_mb']:.0f} MB"
                  + (f", agent node median {row['agent_rss_mb_median']:.0f} MB" if agents else "")
                  + f", total {row['rss_mb_total']:.0f} MB; load average {load:.1f}", flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"seed": args.seed, "policy": str(policy), "cpus": os.cpu_count(), "rows": rows},
                              indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
