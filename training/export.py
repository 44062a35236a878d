"""Write a policy folder (training/policy_folder.py): one TorchScript file per level or per agent,
and its metadata.

    python training/export.py --random --out DIR [--suite static] [--seed 0] [--per-agent]

`--random` writes randomly initialised actors of the paper's shape (training/networks.py), seeded,
so the node graph and `--method hmappo=DIR` have real TorchScript policies to run before trained
weights exist. Exporting a training run (`export.py RUN_DIR --out DIR`) comes with the trainer.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import torch

from hierarchy.config import load_levels
from hierarchy.obs_spec import level_specs, obs_spec, obs_spec_hash
from training.networks import Actor, export_actor
from training.policy_folder import FORMAT, LEVELS, METADATA


def _commit() -> str:
    root = Path(__file__).resolve().parents[1]
    try:
        sha = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                             check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return sha + ("-dirty" if dirty else "")


def export_random(out, suite: str = "static", seed: int = 0, per_agent: bool = False, levels=None) -> dict:
    """Randomly initialised actors for every level of `suite`'s capacities; returns the metadata."""
    levels = levels or load_levels()
    specs = level_specs(levels, suite)
    caps = levels.capacities_for(suite)
    agents = {"cca": 1, "ba": caps.bases, "ua": caps.uavs}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    meta_levels, network = {}, None
    for level in LEVELS:
        spec = specs[level]
        names = [f"{level}.pt"] if not per_agent else [f"{level}_{k}.pt" for k in range(agents[level])]
        for name in names:
            actor = Actor(spec).eval()
            export_actor(actor, out / name)
            network = actor.config
        meta_levels[level] = {
            **({"actors": "shared", "file": names[0]} if not per_agent else {"actors": "per_agent", "files": names}),
            "obs": spec["obs"], "outputs": spec["outputs"], "heads": spec["heads"],
            "state": {"layers": actor.layers, "hidden": actor.hidden},
        }
    meta = {
        "format": FORMAT,
        "obs_spec_hash": obs_spec_hash(levels, suite),
        "suite": suite,
        "capacities": {k: getattr(caps, k) for k in caps.__struct_fields__},
        "obs_spec": obs_spec(levels, suite),
        "levels": meta_levels,
        "network": {"actor": network, "form": "TorchScript StepActor: encoder, 2 LSTMCells, FC, masked heads"},
        "config": {"kind": "random", "seed": seed, "per_agent": per_agent, "torch": torch.__version__},
        "commit": _commit(),
        "validation": None,
    }
    (out / METADATA).write_text(json.dumps(meta, indent=2) + "\n")
    return meta


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="training/export.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", nargs="?", help="a training run to export (not built yet: use --random)")
    p.add_argument("--random", action="store_true", help="randomly initialised actors of the paper's shape")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--suite", default="static", help="whose capacities (levels.yaml `by_suite`); default static")
    p.add_argument("--seed", type=int, default=0, help="torch seed of the random initialisation")
    p.add_argument("--per-agent", action="store_true", help="one file per agent (independent actors)")
    args = p.parse_args(argv)
    if not args.random:
        print("training/export.py: exporting a training run comes with the trainer; use --random", file=sys.stderr)
        return 2
    if args.run_dir:
        print("training/export.py: --random takes no RUN_DIR", file=sys.stderr)
        return 2
    meta = export_random(args.out, args.suite, args.seed, args.per_agent)
    files = sorted(f.name for f in Path(args.out).glob("*.pt"))
    print(f"wrote {args.out}: {', '.join(files)} and {METADATA} (obs_spec_hash {meta['obs_spec_hash']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
