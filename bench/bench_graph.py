"""The ROS 2 graph's figures: per-tick latency (world state published -> every UAV's command received
by the simulator) median and p99, the wall time of a full static episode in lockstep, start-up (every
node matched) apart, and memory per node; one process per node and composed, with exported
TorchScript policies (randomly initialised, `training/export.py --random`, argmax) and with the
scripted hierarchy.

    .venv/bin/python bench/bench_graph.py [--seed 0] [--runs 1] [--policy DIR] [--out out/bench_graph.json]

Also each process's CPU time per step (start-up excluded). Goals (2 cores): tick median <= 20 ms and p99 <= 100 ms one-process-per-node with TorchScript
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

from firefight_ros.graph import Graph, GraphConfig

CONFIGS = [  # (label, policy kind, composed)
    ("TorchScript, one process per node", "torchscript", False),
    ("TorchScript, composed", "torchscript", True),
    ("scripted, one process per node", "scripted", False),
    ("scripted, composed", "scripted", True),
]


def cpu_seconds(graph) -> dict:
    """CPU time (user + system) of each process so far, from /proc."""
    tick = os.sysconf("SC_CLK_TCK")
    out = {}
    for name, proc in graph.procs.items():
        try:
            fields = Path(f"/proc/{proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        out[name] = (int(fields[11]) + int(fields[12])) / tick
    return out


def run(policy: str, composed: bool, seed: int, domain_id: int, use_sim_time: bool = False) -> dict:
    """One episode; also each process's CPU time per step over the episode (start-up excluded:
    sampled when the simulator logs that every node matched, and last before it exits)."""
    graph = Graph(GraphConfig(suite="static", seed=seed, policy=policy, composed=composed, domain_id=domain_id,
                              lockstep_timeout_s=30.0, use_sim_time=use_sim_time))
    log = graph.run_dir / "logs" / ("container.log" if composed else "sim.log")
    at_start, last = {}, {}

    def sample():
        nonlocal at_start, last
        now = cpu_seconds(graph)
        if len(now) == len(graph.procs):
            last = now
        if not at_start and log.exists() and "every node matched" in log.read_text():
            at_start = now
        time.sleep(0.05)
    t0 = time.monotonic()
    graph.start()
    try:
        result = graph.wait(900, on_tick=sample)
    finally:
        graph.stop()
        graph.cleanup()
    steps = result["metrics"]["steps"]
    result["graph"]["launch_to_end_s"] = time.monotonic() - t0
    result["graph"]["cpu_ms_per_step"] = {n: (last[n] - at_start.get(n, 0.0)) / steps * 1000 for n in last}
    return result


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--runs", type=int, default=1, help="repeats of each configuration")
    p.add_argument("--policy", help="a policy folder (default: a random one exported with seed 0)")
    p.add_argument("--only", help="comma-separated config numbers (1-4) to run")
    p.add_argument("--use-sim-time", action="store_true", help="the agent nodes on /clock (default: wall time)")
    p.add_argument("--out", default="out/bench_graph.json")
    args = p.parse_args(argv)
    policy = args.policy
    if policy is None:
        from firefight.training.export import export_random
        policy = tempfile.mkdtemp(prefix="bench-policy-")
        export_random(policy, "static", seed=0)
    rows = []
    chosen = [CONFIGS[int(k) - 1] for k in args.only.split(",")] if args.only else CONFIGS
    for label, kind, composed in chosen:
        for r in range(args.runs):
            load = os.getloadavg()[0]
            res = run(policy if kind == "torchscript" else "scripted", composed, args.seed, 60 + len(rows),
                      args.use_sim_time)
            g, m = res["graph"], res["metrics"]
            rss = g["rss_mb"]
            agents = [v for k, v in rss.items() if k != "container"]
            row = {"config": label + (" (agents on sim time)" if args.use_sim_time else ""), "run": r, "steps": m["steps"], "J": m["J"],
                   "tick_median_ms": g["tick_latency_ms_median"], "tick_p99_ms": g["tick_latency_ms_p99"],
                   "episode_wall_s": g["episode_wall_s"], "startup_s": g["startup_s"], "warmup_s": g["warmup_s"],
                   "timeouts": g["lockstep_timeouts"], "sim_peak_rss_mb": g["peak_rss_mb"],
                   "agent_rss_mb_median": sorted(agents)[len(agents) // 2] if agents else None,
                   "rss_mb_total": g["rss_mb_total"] + g["peak_rss_mb"],  # agents now + the sim's (or container's) peak
                   "cpu_ms_per_step_total": sum(g["cpu_ms_per_step"].values()),
                   "cpu_ms_per_step": g["cpu_ms_per_step"], "load_avg_1min_before": load}
            rows.append(row)
            print(f"{label} (run {r}): {m['steps']} steps, tick median {row['tick_median_ms']:.1f} ms, p99 "
                  f"{row['tick_p99_ms']:.1f} ms, episode {row['episode_wall_s']:.1f} s, start-up "
                  f"{row['startup_s']:.1f} s, timeouts {row['timeouts']}, memory: sim {row['sim_peak_rss_mb']:.0f} MB"
                  + (f", agent node median {row['agent_rss_mb_median']:.0f} MB" if agents else "")
                  + f", total {row['rss_mb_total']:.0f} MB; CPU {row['cpu_ms_per_step_total']:.1f} ms per step over "
                  f"every process; load average {load:.1f}", flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"seed": args.seed, "policy": str(policy), "cpus": os.cpu_count(), "rows": rows},
                              indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
