"""What one PPO mini-batch costs the UA actors at the paper's sizes: forward + backward of the
encoder, the 2-layer LSTM(256) and the FC/head, on synthetic sequences (20 steps each), for one
shared actor over all the rows and for ten per-agent actors each on its tenth, at mini-batch sizes
that one and two workers see (docs/journal.md, 'Training throughput': what bounds it).

    .venv/bin/python bench/bench_actor_update.py [--seqs 400,200,100,50] [--repeats 5]

Best of `--repeats` per row, one torch thread; the LSTM's rate in GFLOP/s counts its matrix
products only (forward 2 x 4H(I + H) per layer and step, backward twice that).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path


import torch

from firefight.levels.config import load_levels
from firefight.levels.obs_spec import level_specs
from firefight.training.networks import Actor

T, AGENTS = 20, 10


def best_ms(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best


def parts(actor: Actor, obs: torch.Tensor, repeats: int) -> dict:
    """ms of forward + backward per part on obs (n, T, D)."""
    n = obs.shape[0]
    flat = obs.reshape(n * T, -1)
    z = torch.randn(n, T, actor.encoder.out_features, requires_grad=True)
    y = torch.randn(n, T, actor.hidden, requires_grad=True)
    h0 = torch.zeros(actor.layers, n, actor.hidden)
    return {"encoder": best_ms(lambda: actor.encoder(flat).square().mean().backward(), repeats),
            "lstm": best_ms(lambda: actor.lstm(z, (h0, h0))[0].square().mean().backward(), repeats),
            "fc_head": best_ms(lambda: actor.head(actor.fc(y)).square().mean().backward(), repeats)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seqs", default="400,200,100,50", help="sequences per mini-batch, all agents together")
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    torch.manual_seed(0)
    spec = level_specs(load_levels(), "static")["ua"]
    actors = [Actor(spec) for _ in range(AGENTS)]  # hmappo.yaml's actor: LSTM 2 x 256, FC 128/64
    a = actors[0]
    flops_per_row = 3 * sum(2 * 4 * a.hidden * (i + a.hidden) for i in (a.encoder.out_features, *[a.hidden] * (a.layers - 1)))
    print(f"UA actor, paper sizes: {sum(q.numel() for q in a.parameters()):,} parameters, encoder out "
          f"{a.encoder.out_features}, LSTM {a.layers} x {a.hidden}; load average {os.getloadavg()[0]:.1f}")
    print("| sequences per mini-batch | form | rows per call | encoder ms | LSTM ms | FC+head ms | total ms | rows/s | LSTM GFLOP/s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in (int(x) for x in args.seqs.split(",")):
        obs = torch.randn(n, T, spec["obs"])
        for form, calls in (("one shared actor", [(a, obs)]),
                            ("ten per-agent actors", [(actors[k], obs[k::AGENTS]) for k in range(AGENTS)])):
            ms = {"encoder": 0.0, "lstm": 0.0, "fc_head": 0.0}
            for actor, part in calls:
                for k, v in parts(actor, part, args.repeats).items():
                    ms[k] += v
            total = sum(ms.values())
            print(f"| {n} | {form} | {calls[0][1].shape[0] * T} | {ms['encoder']:.1f} | {ms['lstm']:.1f} | "
                  f"{ms['fc_head']:.1f} | {total:.1f} | {n * T / total * 1e3:,.0f} | "
                  f"{flops_per_row * n * T / ms['lstm'] / 1e6:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
