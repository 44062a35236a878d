# The paper's soft old-policy update (Algorithm A1 line 57) instead of the hard copy.
extends: hmappo.yaml
name: hmappo_soft
old_policy: soft
tau: 0.001                  # paper Algorithm A1
