# Ablation A3 (paper §5.4): the LSTMs replaced by 3-layer MLPs of 256 (actor) and 512 (critic).
extends: hmappo.yaml
name: a3_mlp
actor: {core: mlp}          # paper §5.4 A3: LSTM -> 3-layer MLP 256
critic: {core: mlp}         # assumption: the critic's LSTM goes too (its width kept)
