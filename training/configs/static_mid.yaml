# static with mid-size networks: the longer CPU run whose validation curve docs/journal.md shows.
extends: small_learn.yaml
name: static_mid
suite: static              # the benchmark policy trains on static
entropy_coef: 0.05         # assumption, chosen on validation seeds (docs/training.md)
lr_actor: 3.0e-4           # paper §5.2
total_updates: 200
time_limit_min: 45         # the run's wall budget here; lr follows total_updates
validation: {seeds: [10000, 10019], every_updates: 5, greedy: false}   # sampled, seeded (hmappo_sample); argmax at the end
