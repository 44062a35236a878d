"""Write a policy folder (firefight/policies.py): one TorchScript file per level or per agent,
and its metadata.

    python training/export.py --random --out DIR [--suite static] [--seed 0] [--per-agent]

    python training/export.py RUN_DIR --out DIR [--check-steps 1000]

`--random` writes randomly initialised actors of the paper's shape (training/networks.py), seeded,
so the node graph and `--method hmappo=DIR` have real TorchScript policies to run before trained
weights exist. `RUN_DIR` exports a training run (training/train.py; also done at the end of
training into RUN_DIR/policy): its checkpoint's actors, scripted, one file per level (shared
actor) or per agent (per-agent actors, or a shared actor with its agent id baked in), with the
training config, commit and last validation metrics in policy.json. Before writing the metadata it
checks that every TorchScript file gives the eager training form's action probabilities, each
agent at batch 1 with its state carried, over `--check-steps` simulation steps of the run's suite
(validation seeds), and records the largest difference.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import torch

from firefight.levels.config import load_levels
from firefight.levels.obs_spec import level_specs, obs_spec, obs_spec_hash
from firefight.policies import FORMAT, LEVELS, METADATA, ScriptedPolicy
from firefight.training.config import to_dict
from firefight.training.models import load_run
from firefight.training.networks import Actor, export_actor
from firefight.training.rollout import Players, make_venv, play_step


def git_commit() -> str:
    """The checkout's commit, "-dirty" when tracked files differ from it."""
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
        "network": {"actor": network,
                    "form": "TorchScript StepActor: encoder (dense where small), fused LSTM cells, FC, masked heads"},
        "config": {"kind": "random", "seed": seed, "per_agent": per_agent, "torch": torch.__version__},
        "commit": git_commit(),
        "validation": None,
    }
    (out / METADATA).write_text(json.dumps(meta, indent=2) + "\n")
    return meta


def export_run(run_dir, out, check_steps: int = 1000, tolerance: float = 1e-4) -> dict:
    """Export a training run's actors to a policy folder; returns the metadata."""
    run_dir, out = Path(run_dir), Path(out)
    cfg, levels, scenario, models, ck = load_run(run_dir)
    out.mkdir(parents=True, exist_ok=True)
    specs = level_specs(levels, scenario.name)
    meta_levels, modules = {}, {}
    for level, m in models.items():
        spec = specs[level]
        if level in cfg.rule_levels:  # no network: the folder names the rule the level plays
            meta_levels[level] = {"actors": "rule", "rule": "scripted", "obs": spec["obs"], "outputs": spec["outputs"],
                                  "heads": spec["heads"]}
            continue
        if m.per_agent_actors or m.actors[0].agent_embedding is not None:
            names = [f"{level}_{k}.pt" for k in range(m.n_agents)]
            for k, name in enumerate(names):
                actor = m.actors[k if m.per_agent_actors else 0].eval()
                modules[(level, k)] = export_actor(actor, out / name, agent=k)
            entry = {"actors": "per_agent", "files": names,
                     "weights": "per_agent" if m.per_agent_actors else "shared_with_agent_id"}
        else:
            modules[(level, None)] = export_actor(m.actors[0].eval(), out / f"{level}.pt")
            entry = {"actors": "shared", "file": f"{level}.pt", "weights": "shared"}
        meta_levels[level] = {**entry, "obs": spec["obs"], "outputs": spec["outputs"], "heads": spec["heads"],
                              "state": {"layers": m.actors[0].layers, "hidden": m.actors[0].hidden}}
    check = check_export(models, modules, cfg, levels, scenario, check_steps)
    if check["max_prob_diff"] > tolerance:
        raise RuntimeError(f"export check failed: TorchScript and eager probabilities differ by "
                           f"{check['max_prob_diff']:.2e} > {tolerance} ({check})")
    validation = None
    metrics = run_dir / "metrics.csv"
    if metrics.exists():
        rows = [r for r in csv.DictReader(open(metrics)) if r.get("val_J_median") not in (None, "")]
        if rows:
            validation = {k: (float(v) if k != "val_seeds" else v) for k, v in rows[-1].items()
                          if k.startswith("val_") or k in ("update", "env_steps", "wall_s")}
    caps = levels.capacities_for(scenario.name)
    meta = {
        "format": FORMAT,
        "obs_spec_hash": obs_spec_hash(levels, scenario.name),
        "suite": scenario.name,
        "capacities": {k: getattr(caps, k) for k in caps.__struct_fields__},
        "obs_spec": obs_spec(levels, scenario.name),
        "levels": meta_levels,
        "network": {"actor": next(iter(models.values())).actors[0].config,
                    "form": "TorchScript StepActor: encoder (dense where small), fused LSTM cells (or MLP), FC, "
                            "masked heads"},
        "config": {"kind": "trained", **to_dict(cfg), "update": ck["update"], "torch": torch.__version__},
        "commit": (run_dir / "commit.txt").read_text().strip() if (run_dir / "commit.txt").exists() else git_commit(),
        "export_commit": git_commit(),
        "validation": validation,
        "export_check": check,
    }
    if any(isinstance(v, float) and not math.isfinite(v) for v in (validation or {}).values()):
        meta["validation_note"] = "nan: an episode did not end within validation.max_steps"
    (out / METADATA).write_text(json.dumps(meta, indent=2, default=float) + "\n")
    return meta


def check_export(models, modules, cfg, levels, scenario, steps: int) -> dict:
    """Drive the run's suite for `steps` simulation steps (4 environments on validation seeds,
    argmax of the eager actors); at every non-null decision compare each agent's TorchScript
    module (batch 1, its own carried state) with the eager training form (batched, carried state)."""
    caps = levels.capacities_for(scenario.name)
    n_env = 4
    lo = cfg.validation.seeds[0]
    venv = make_venv(cfg, levels, scenario, n_env, 0)
    venv.reset(list(range(lo, lo + n_env)))
    players = Players(models, n_env, venv.n_agents, rules={lv: ScriptedPolicy(lv, caps) for lv in cfg.rule_levels},
                      greedy=True)
    script = {(lv, b, a): None for lv, n in venv.n_agents.items() for b in range(n_env) for a in range(n)}
    worst, compared = 0.0, {lv: 0 for lv in venv.agent_levels}

    def compare(lv, d):
        nonlocal worst
        if d.logits is None:  # a rule level: no network
            return
        heads = models[lv].heads
        with torch.inference_mode():
            p_eager, _ = heads.view(d.logits, d.mask)
            for r in range(d.live.size):
                b, a = int(d.env[r]), int(d.agent[r])
                module = modules.get((lv, None)) or modules[(lv, a)]
                state = script[(lv, b, a)] or module.initial_state(1)
                ls, script[(lv, b, a)] = module(d.obs[r:r + 1], d.mask[r:r + 1], state)
                p_script, head_mask = heads.view(ls, d.mask[r:r + 1])
                diff = (p_script.exp() - p_eager[r:r + 1].exp()).abs().masked_fill(~head_mask, 0.0)
                worst = max(worst, float(diff.max()))
                compared[lv] += 1

    for _ in range(max(1, steps // n_env)):
        for end in play_step(venv, players, compare):
            for lv, n in venv.n_agents.items():
                for a in range(n):
                    script[(lv, end.env, a)] = None
    return {"sim_steps": max(1, steps // n_env) * n_env, "decisions": compared, "max_prob_diff": worst}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="training/export.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", nargs="?", help="a training run to export (training/train.py --out RUN_DIR)")
    p.add_argument("--random", action="store_true", help="randomly initialised actors of the paper's shape")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--suite", default="static", help="whose capacities (levels.yaml `by_suite`); default static")
    p.add_argument("--seed", type=int, default=0, help="torch seed of the random initialisation")
    p.add_argument("--per-agent", action="store_true", help="one file per agent (independent actors)")
    p.add_argument("--check-steps", type=int, default=1000, help="simulation steps of the TorchScript == eager check")
    args = p.parse_args(argv)
    if not args.random:
        if not args.run_dir:
            print("training/export.py: give RUN_DIR or --random", file=sys.stderr)
            return 2
        meta = export_run(args.run_dir, args.out, args.check_steps)
        files = sorted(f.name for f in Path(args.out).glob("*.pt"))
        print(f"wrote {args.out}: {', '.join(files)} and {METADATA}; TorchScript == eager over "
              f"{meta['export_check']['sim_steps']} steps ({meta['export_check']['decisions']} decisions), "
              f"max probability difference {meta['export_check']['max_prob_diff']:.1e}")
        return 0
    if args.run_dir:
        print("training/export.py: --random takes no RUN_DIR", file=sys.stderr)
        return 2
    meta = export_random(args.out, args.suite, args.seed, args.per_agent)
    files = sorted(f.name for f in Path(args.out).glob("*.pt"))
    print(f"wrote {args.out}: {', '.join(files)} and {METADATA} (obs_spec_hash {meta['obs_spec_hash']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
