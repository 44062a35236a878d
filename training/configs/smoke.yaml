# The short end-to-end run on this 2-core machine: scale-small, small networks, 40 updates
# (~1 min of training on an idle machine, a few under the load of other jobs; docs/training.md).
extends: hmappo.yaml
name: smoke
suite: scale-small         # 2 bases, 6 UAVs, 5 hotspots, spread off (docs/assumptions.md)
num_envs: 16
workers: 1                 # one process: the tests and the short run stay one (two give 1.2x here: tiny networks, per-step overhead)
rollout_steps: 100         # shorter than the paper's 200 to fit the budget
total_updates: 40          # 64,000 env steps: validation J ~10 against ~100 for random masked (docs/training.md)
actors: shared_id          # one actor per level with agent ids: fewer calls per step
actor: {hidden: 64, layers: 1, fc: [64, 32], channels: 8, vector_hidden: 32}
critic: {hidden: 64, layers: 1, fc: [64, 32, 16]}
lr_actor: 3.0e-3           # assumption: larger steps for a short run, chosen on validation seeds 10000+ only
lr_critic: 3.0e-3
lr_final: 1.0e-3
torch_threads: 1
# validation by sampled play (hmappo_sample), seeded; `firefight eval --methods hmappo=DIR` plays argmax
validation: {seeds: [10000, 10007], every_updates: 10, max_steps: 0, greedy: false}
checkpoint_every: 10
