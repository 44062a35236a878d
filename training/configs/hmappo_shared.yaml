# One actor per level, shared by its agents, with the agent's id (issue 10: measured beside per-agent).
extends: hmappo.yaml
name: hmappo_shared
actors: shared_id
