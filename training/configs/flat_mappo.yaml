# Flat MAPPO = ablation A2 (paper §5.3-5.4): the ten UAVs as agents with no CCA or BAs, each seeing
# 84 features (its own 29, 10 global hotspot slots, 5 source slots) and choosing its macro-action
# and target itself; one shared critic. Same networks and PPO as hmappo.yaml.
extends: hmappo.yaml
name: flat_mappo
hierarchy: flat_mappo      # paper §5.3
trained_levels: [flat]
reward_clip: {}            # the UA reward needs no cap (levels.yaml scales it to O(1) per step)
