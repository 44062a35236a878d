# static with smoke's settings (tiny networks, lr 3e-3 -> 1e-3): the static run of docs/training.md.
extends: smoke.yaml
name: static_smoke
suite: static              # the benchmark policy trains on static
total_updates: 600         # the lr schedule's length (~25 min here); the run stops at time_limit_min at the latest
time_limit_min: 55         # inside the issue's 60-minute budget, the export after it
validation: {seeds: [10000, 10019], every_updates: 20, max_steps: 0, greedy: false}
