# Flat MAPPO's short end-to-end run: smoke.yaml's scale-small settings and tiny networks.
extends: smoke.yaml
name: flat_smoke
hierarchy: flat_mappo
trained_levels: [flat]
reward_clip: {}
