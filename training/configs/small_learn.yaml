# scale-small with mid-size networks: the learning-curve run on CPU (docs/training.md).
extends: hmappo.yaml
name: small_learn
suite: scale-small
num_envs: 16
rollout_steps: 200          # paper §5.2
total_updates: 60
actors: shared_id           # one actor per level with ids: every agent's samples train it
actor: {hidden: 64, layers: 1, fc: [64, 32], channels: 16, vector_hidden: 32}
critic: {hidden: 128, layers: 1, fc: [64, 32, 16]}
lr_actor: 1.0e-3            # assumption, chosen on validation seeds only
lr_critic: 1.0e-3
lr_final: 1.0e-4
torch_threads: 1
validation: {seeds: [10000, 10019], every_updates: 5, greedy: false}
checkpoint_every: 5
