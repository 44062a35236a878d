# scale-large capacities (levels.yaml by_suite): CCA input 271, critic 641, 5 bases, 20 UAVs.
extends: hmappo.yaml
name: hmappo_large
suite: scale-large
num_envs: 8                 # assumption: half the environments, each twice the agents
