# One actor per level, shared by its agents, with the agent's id (measured beside per-agent: docs/training.md).
extends: hmappo.yaml
name: hmappo_shared
actors: shared_id
