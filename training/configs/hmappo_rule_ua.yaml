# H-MAPPO at the paper's sizes with the UAs playing the scripted rule (`rule_levels`, training/config.py):
# an experiment, not the paper's method. The trained UAs converge onto the rule (docs/training.md, the
# level-by-level diagnosis), so here the run's hour goes to the CCA and the BAs alone.
extends: hmappo.yaml
name: hmappo_rule_ua
rule_levels: [ua]
