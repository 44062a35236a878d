# H-MAPPO-LSTM at the paper's sizes, kickstarted from the scripted hierarchy (not in the paper):
# for the first updates the actor loss adds the cross-entropy to the scripted rule's action on the
# learner's own states, its weight falling linearly to 0; plain PPO after (training/config.py).
extends: hmappo.yaml
name: hmappo_kickstart
total_updates: 170         # what 60 minutes hold here from scratch (docs/training.md); the teacher's labels cost more
time_limit_min: 60         # the issue's budget
kickstart_coef: 1.0        # assumption: the cross-entropy's weight at the first update
kickstart_updates: 50      # assumption: falls to 0 over the first 50 updates (~17 min), PPO alone after
validation: {seeds: [10000, 10019], every_updates: 34, max_steps: 0}
