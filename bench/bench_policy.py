"""One agent's policy call at batch 1 on one torch thread, as a node makes it: the exported
TorchScript deployment form (training/networks.py StepActor: two LSTMCells) beside the training
form (nn.LSTM), per level, with randomly initialised weights of the paper's shape.

    .venv/bin/python bench/bench_policy.py [--calls 3000] [--seed 0]

Median and p99 per call in ms; the machine's load average is printed with them.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from hierarchy.config import load_levels
from hierarchy.obs_spec import level_specs
from training.networks import Actor, export_actor
from training.policy_folder import TorchScriptPolicy, use_one_thread


def timed(call, n: int) -> np.ndarray:
    out = np.empty(n)
    for k in range(n):
        t0 = time.perf_counter()
        call()
        out[k] = time.perf_counter() - t0
    return out * 1000.0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--calls", type=int, default=3000)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    use_one_thread()
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    specs = level_specs(load_levels(), "static")
    print(f"batch 1, {torch.get_num_threads()} torch thread, {args.calls} calls; load average "
          f"{os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory() as tmp:
        for level in ("cca", "ba", "ua"):
            spec = specs[level]
            actor = Actor(spec).eval()
            export_actor(actor, Path(tmp) / f"{level}.pt")
            policy = TorchScriptPolicy(Path(tmp) / f"{level}.pt")  # as the node loads and calls it
            obs = rng.random((1, spec["obs"]), dtype=np.float32)
            mask = rng.random((1, spec["outputs"])) > 0.3
            state = policy.initial_state(1)
            eager_state = actor.initial_state(1)
            o, m = torch.from_numpy(obs), torch.from_numpy(mask)

            def deployed():
                policy(obs, mask, state)

            def training_form():
                with torch.inference_mode():
                    actor(o, m, eager_state)
            for fn in (deployed, training_form):  # warm-up (TorchScript profiles its first calls)
                timed(fn, 200)
            d, t = timed(deployed, args.calls), timed(training_form, args.calls)
            print(f"{level:>3}: exported TorchScript (LSTMCells) median {np.median(d):.3f} ms, p99 "
                  f"{np.percentile(d, 99):.3f} ms | training form (nn.LSTM) median {np.median(t):.3f} ms, p99 "
                  f"{np.percentile(t, 99):.3f} ms | {sum(x.numel() for x in actor.parameters()):,} parameters")
    return 0


if __name__ == "__main__":
    sys.exit(main())
