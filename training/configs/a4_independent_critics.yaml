# Ablation A4 (paper §5.4): independent per-agent critics instead of one per level.
extends: hmappo.yaml
name: a4_independent_critics
critics: per_agent          # paper §5.4 A4
