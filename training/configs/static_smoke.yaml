# static with smoke's settings (tiny networks, lr 3e-3): the longer static run of docs/training.md.
extends: smoke.yaml
name: static_smoke
suite: static              # issue 10: the benchmark policy trains on static
total_updates: 300         # the lr schedule's length; the run stops at time_limit_min
time_limit_min: 22         # what was left before the deadline here
validation: {seeds: [10000, 10019], every_updates: 10, max_steps: 0, greedy: false}
