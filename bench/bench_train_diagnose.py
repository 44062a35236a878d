"""Diagnostics of a training run (docs/training.md, 'What is known'):

    .venv/bin/python bench/bench_train_diagnose.py RUN_DIR [--steps 300] [--seeds 10000-10019]

1. What the argmax UA picks when it has a choice, on validation seeds 10000-10007 of the run's
   suite: (options offered, option taken, has a task) -> count (macro heads: 0 goto_water,
   1 scoop, 2 goto_hotspot, 3 drop, 4 return / stand by); and how the argmax CCA spreads a
   decision's hotspot slots over the bases (the share sent to its most-used base), beside the
   scripted rule's picks on the same observations.
2. Does one PPO update move each level's policy towards its advantages: on a fresh rollout of the
   run's config, the correlation between the change of each policy sample's log-prob over one
   update and its advantage (positive: the step goes the right way).
3. Each level replaced by random masked play, the others as trained, argmax and sampled (seeded):
   validation J on `--seeds` (validation seeds only); then each level replaced by its scripted
   rule (the `scripted` method's, greedy), the others as trained.
4. How much each level's choices can matter, whatever the run: one level random masked, the other
   two playing their scripted rules, beside all three scripted.
A level the run's config plays by its rule (`rule_levels`) plays the rule throughout and has no
rows in 1 and 2.
"""

from __future__ import annotations

import argparse
import collections
import sys
from pathlib import Path


import msgspec
import numpy as np
import torch

from firefight.policies import ScriptedPolicy
from firefight.runtime.vec_env import LEVELS
from firefight.training.models import load_run
from firefight.training.rollout import Collector, Players, make_venv, play_step, validate
from firefight.training.train import make_sequences, update_level


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir")
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--seeds", default="10000-10019", help="validation seeds FIRST-LAST")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    run = Path(args.run_dir)
    cfg, levels, sc, models, ck = load_run(run)
    print(f"{run}: update {ck['update']}, suite {sc.name}")

    venv = make_venv(cfg, levels, sc, 8, 0)
    venv.reset(list(range(10000, 10008)))
    picks = collections.Counter()
    top_share = {"trained": [], "scripted": []}  # per CCA decision with >= 2 slots assigned
    caps = levels.capacities_for(sc.name)
    rule = ScriptedPolicy("cca", caps)
    rules = {lv: ScriptedPolicy(lv, caps) for lv in cfg.rule_levels}
    players = Players(models, 8, venv.n_agents, rules=rules, greedy=True)

    def tally(lv, d):
        if d.logits is None:  # a rule level
            return
        obs, mask, act = d.rows.obs[d.live], d.rows.mask[d.live], d.actions[d.live]
        if lv == "cca":
            ruled = models[lv].heads.rule_actions(rule(obs, mask, None)[0], mask)
            for who, picked in (("trained", act), ("scripted", ruled)):
                for row in picked:
                    bases = row[row >= 0]
                    if bases.size >= 2:
                        top_share[who].append(np.bincount(bases).max() / bases.size)
        if lv == "ua":
            for r in np.flatnonzero(models[lv].heads.has_choice(mask)):
                offered = tuple(int(x) for x in np.flatnonzero(mask[r, :5]))
                picks[(offered, int(act[r, 0]), bool(obs[r, 0]))] += 1

    for _ in range(args.steps):
        play_step(venv, players, tally)
    print("argmax UA choices (offered, taken, has task): count")
    for k, v in picks.most_common(10):
        print(f"  {k}: {v}")
    for who, shares in top_share.items():
        print(f"argmax CCA, {who}: share of a decision's slots sent to its most-used base, mean "
              f"{np.mean(shares):.3f}, all to one base in {np.mean(np.array(shares) == 1.0):.1%} "
              f"of {len(shares)} decisions with >= 2 slots")

    small = msgspec.structs.replace(cfg, num_envs=8)
    collector = Collector(small, levels, sc, models)
    transitions, table, _ = collector.collect(models, rules=rules)
    table = torch.from_numpy(table)
    gen = torch.Generator().manual_seed(0)
    for lv in transitions:
        m = models[lv]
        seq = make_sequences(transitions[lv], small, m, cfg.reward_clip.get(lv))
        if seq is None:
            continue
        t = seq.tensors()

        def logp():
            with torch.no_grad():
                logits, _ = m.run_actors(m.actors, t.obs, t.mask, (t.actor_h, t.actor_c), t.agent)
                return m.heads.log_prob_entropy(logits, t.mask, t.action)[0].numpy()
        before = logp()
        update_level(m, seq, table, small, gen)
        change = (logp() - before)[seq.choice]
        print(f"{lv}: corr(change of log-prob over one update, advantage) = "
              f"{np.corrcoef(change, seq.adv[seq.choice])[0, 1]:.3f} over {int(seq.choice.sum())} samples")

    for lv in LEVELS:  # reload: the update above moved the weights
        models[lv].load_state_dict(ck["models"][lv])
    lo, hi = (int(x) for x in args.seeds.split("-"))
    for greedy in (True, False):
        play = msgspec.structs.replace(cfg, validation=msgspec.structs.replace(cfg.validation, greedy=greedy, seeds=(lo, hi)))
        replacements = [("random", lv) for lv in ((), ("cca",), ("ba",), ("ua",), ("cca", "ba", "ua"))]
        replacements += [("scripted", lv) for lv in (("cca",), ("ba",), ("ua",))]
        for by, replaced in replacements:
            r = validate(models, play, levels, sc, **{f"replace_{by}": replaced})
            print(f"{'argmax' if greedy else 'sampled'}, {by} {list(replaced) or 'none'}: validation J median "
                  f"{r['val_J_median']:.1f}, mean {r['val_J_mean']:.1f}, containment {r['val_containment_mean']:.1f}% "
                  f"({r['val_seeds']})")
    play = msgspec.structs.replace(cfg, validation=msgspec.structs.replace(cfg.validation, greedy=True, seeds=(lo, hi)))
    for lv in ((), *((x,) for x in LEVELS)):
        r = validate(models, play, levels, sc, replace_random=lv, replace_scripted=LEVELS)
        print(f"rules, random {list(lv) or 'none'}, the other levels scripted: validation J median {r['val_J_median']:.1f}, "
              f"mean {r['val_J_mean']:.1f}, containment {r['val_containment_mean']:.1f}% ({r['val_seeds']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
