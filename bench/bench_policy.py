"""One agent's policy call at batch 1 on one torch thread, as a node makes it (and, on static, the
call of a level's agents batched in one): the exported
TorchScript deployment form (training/networks.py StepActor: one product per LSTM layer, the UA's
encoder folded into dense layers) beside the plain scripted form it replaced (the Actor's own
encoder and one `nn.LSTMCell` per layer) and the eager training form, per level, with randomly
initialised weights of the paper's shape. The forms are timed in alternating blocks, so a ratio
between them is measured side by side.

    .venv/bin/python bench/bench_policy.py [--calls 3000] [--seed 0] [--table15] [--folder DIR]

Median and p99 per call in ms; the machine's load average is printed with them.

`--table15` adds the paper's Table-15 metric per scale (docs/training.md): the mean decision time
of all levels per simulation step, UAs every step, BAs every 2, CCA every 6, i.e.
N x t_UA + M x t_BA / 2 + t_CCA / 6 with every agent at batch 1 (as the nodes run), and the same
with each level batched over its agents (one call of N rows, one of M rows); beside it, the bytes
of weights those batched calls read per step and one matrix-vector product over as many bytes,
the floor of any fp32 form on this machine (the weights do not fit in a core's L2). `--folder DIR` times
an exported policy folder (e.g. a trained run's) instead of random weights of the paper's shape.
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
from torch import Tensor, nn

from firefight.levels.config import load_levels
from firefight.levels.obs_spec import level_specs
from firefight.training.networks import MASKED, Actor, export_actor
from firefight.policies import TorchScriptPolicy, use_one_thread


class CellsForm(nn.Module):
    """The plain deployment form, for comparison, as exported until commit 45bfadb: the Actor's
    encoder plus the agent id's code (zeros here), an nn.LSTMCell per layer, FC."""

    def __init__(self, actor: Actor):
        super().__init__()
        self.encoder, self.fc, self.head, self.masked = actor.encoder, actor.fc, actor.head, MASKED
        self.register_buffer("agent_code", torch.zeros(actor.encoder.out_features))
        self.cells = nn.ModuleList()
        for k in range(actor.layers):
            cell = nn.LSTMCell(actor.lstm.input_size if k == 0 else actor.hidden, actor.hidden)
            names = ("weight_ih", "weight_hh", "bias_ih", "bias_hh")
            cell.load_state_dict({n: getattr(actor.lstm, f"{n}_l{k}") for n in names})
            self.cells.append(cell)
        self.hidden, self.layers = actor.hidden, actor.layers

    @torch.jit.export
    def initial_state(self, batch: int) -> tuple[Tensor, Tensor]:
        z = torch.zeros(batch, self.layers, self.hidden)
        return z, z.clone()

    def forward(self, obs: Tensor, mask: Tensor, state: tuple[Tensor, Tensor]) -> tuple[Tensor, tuple[Tensor, Tensor]]:
        h, c = state
        x = self.encoder(obs) + self.agent_code
        hs: list[Tensor] = []
        cs: list[Tensor] = []
        k = 0
        for cell in self.cells:
            x, ck = cell(x, (h[:, k], c[:, k]))
            hs.append(x)
            cs.append(ck)
            k += 1
        return self.head(self.fc(x)).masked_fill(~mask, self.masked), (torch.stack(hs, 1), torch.stack(cs, 1))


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
    p.add_argument("--table15", action="store_true", help="the per-step decision time of all levels, per scale")
    p.add_argument("--folder", help="with --table15: a policy folder to time (its suite's capacities); default random weights")
    args = p.parse_args(argv)
    if args.calls < 5:
        p.error(f"--calls: at least 5 (the forms are timed in five alternating blocks), got {args.calls}")
    if args.folder and not args.table15:
        p.error("--folder: times a folder with --table15 only")
    if args.table15:
        return table15(args)
    use_one_thread()
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    specs = level_specs(load_levels(), "static")
    agents = {"cca": 1, "ba": 3, "ua": 10}  # static's; a level's agents batched in one call
    print(f"{torch.get_num_threads()} torch thread, {args.calls} calls per form; load average "
          f"{os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory() as tmp:
        for level in ("cca", "ba", "ua"):
            spec = specs[level]
            actor = Actor(spec).eval()
            export_actor(actor, Path(tmp) / f"{level}.pt")
            torch.jit.save(torch.jit.script(CellsForm(actor).eval()), str(Path(tmp) / f"{level}_cells.pt"))
            # both loaded and called as a node loads and calls its policy
            policy, cells = (TorchScriptPolicy(Path(tmp) / f"{level}{f}.pt") for f in ("", "_cells"))
            for rows in sorted({1, agents[level]}):
                obs = rng.random((rows, spec["obs"]), dtype=np.float32)
                mask = rng.random((rows, spec["outputs"])) > 0.3
                state = policy.initial_state(rows)
                o, m = torch.from_numpy(obs), torch.from_numpy(mask)

                def training_form():  # the module alone: no numpy conversions, which the other two pay
                    with torch.inference_mode():
                        actor(o, m, state)
                forms = {"exported": lambda: policy(obs, mask, state), "plain cells": lambda: cells(obs, mask, state),
                         "training form": training_form}
                times = {name: [] for name in forms}
                for fn in forms.values():  # warm-up (TorchScript profiles its first calls)
                    timed(fn, 200)
                for _ in range(5):  # alternating blocks: the forms share the machine's drift
                    for name, fn in forms.items():
                        times[name].append(timed(fn, args.calls // 5))
                med = {name: float(np.median(np.concatenate(t))) for name, t in times.items()}
                p99 = {name: float(np.percentile(np.concatenate(t), 99)) for name, t in times.items()}
                print(f"{level:>3} batch {rows:>2}: "
                      + " | ".join(f"{name} median {med[name]:.3f} ms, p99 {p99[name]:.3f} ms" for name in forms)
                      + f" | exported / plain cells {med['exported'] / med['plain cells']:.2f}"
                      + f" | {sum(x.numel() for x in actor.parameters()):,} parameters")
    return 0


def table15(args) -> int:
    """Table-15 metric per scale: mean decision time of all levels per simulation step."""
    from sim_node.scenario import load_scenario
    from firefight.training.export import export_random
    from firefight.policies import load_policy_folder
    use_one_thread()
    rng = np.random.default_rng(args.seed)
    levels = load_levels()
    print(f"Table-15 metric, {torch.get_num_threads()} torch thread, {args.calls} calls per row; load average "
          f"{os.getloadavg()[0]:.1f}")
    suites = ["scale-small", "scale-medium", "scale-large"]
    with tempfile.TemporaryDirectory() as tmp:
        for suite in suites:
            sc = load_scenario(suite)
            if args.folder:
                folder_path = Path(args.folder)
            else:
                folder_path = Path(tmp) / suite
                export_random(folder_path, suite, args.seed)
            folder = load_policy_folder(folder_path, levels, suite)
            rules = [lv for lv, entry in folder.meta["levels"].items() if entry["actors"] == "rule"]
            if rules:
                print(f"{folder_path}: level(s) {rules} play the scripted rule (rule_levels): no network to time",
                      file=sys.stderr)
                return 2
            specs = level_specs(levels, suite)
            n = {"cca": 1, "ba": sc.n_bases, "ua": sc.n_uavs}
            every = {"cca": 6, "ba": 2, "ua": 1}
            one, batched, parts, weight_mb = 0.0, 0.0, [], 0.0
            for level in ("cca", "ba", "ua"):
                policy = folder.policy(level, 0)
                spec = specs[level]
                # what a batched call must read whatever its batch: the level's weights, once per call
                weight_mb += sum(q.numel() * q.element_size() for q in policy.module.parameters()) / 1e6 / every[level]
                for rows, out in ((1, "one"), (n[level], "batched")):
                    obs = rng.random((rows, spec["obs"]), dtype=np.float32)
                    mask = rng.random((rows, spec["outputs"])) > 0.3
                    state = policy.initial_state(rows)
                    timed(lambda: policy(obs, mask, state), 200)
                    t = timed(lambda: policy(obs, mask, state), args.calls)
                    med = float(np.median(t))
                    if out == "one":
                        one += n[level] * med / every[level]
                        parts.append(f"{level} {med:.3f} ms (p99 {np.percentile(t, 99):.3f}) x{n[level]}/{every[level]}")
                        if level == "ua":
                            ua_one = (med, float(np.percentile(t, 99)))
                    else:
                        batched += med / every[level]
            # the floor of any fp32 form: one matrix-vector product reading the same bytes
            matrix = torch.rand(int(weight_mb * 1e6 / 4) // 1024, 1024)
            vector = torch.rand(1024)
            timed(lambda: torch.mv(matrix, vector), 50)
            floor = float(np.median(timed(lambda: torch.mv(matrix, vector), args.calls)))
            print(f"{suite}: per step, every agent at batch 1: {one:.3f} ms; each level batched: {batched:.3f} ms "
                  f"({weight_mb:.1f} MB of weights read per step; one matrix-vector product over as many bytes "
                  f"{floor:.3f} ms); "
                  f"one UAV node's decision: median {ua_one[0]:.3f} ms, p99 {ua_one[1]:.3f} ms  [{'; '.join(parts)}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
