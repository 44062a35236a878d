# Ablation A5 (paper §5.4): no hierarchical reward mix, the BA learns from its local reward only.
extends: hmappo.yaml
name: a5_alpha0
alpha: 0.0                  # paper §5.4 A5 (levels.yaml rewards.ba.alpha is 0.4)
