# Under 2 minutes end to end on this 2-core machine: scale-small, small networks, a few updates.
extends: hmappo.yaml
name: smoke
suite: scale-small         # 2 bases, 6 UAVs, 5 hotspots, spread off (SPEC §1)
num_envs: 8
rollout_steps: 100         # shorter than the paper's 200 to fit the budget
total_updates: 6
actors: shared_id          # one actor per level with agent ids: fewer calls per step
actor: {hidden: 64, layers: 1, fc: [64, 32], channels: 8, vector_hidden: 32}
critic: {hidden: 64, layers: 1, fc: [64, 32, 16]}
lr_actor: 1.0e-3           # assumption: larger steps for a short run (chosen on validation seeds only)
lr_critic: 1.0e-3
lr_final: 3.0e-4
validation: {seeds: [10000, 10007], every_updates: 3, max_steps: 0}
checkpoint_every: 3
