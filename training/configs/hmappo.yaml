# H-MAPPO-LSTM at the paper's sizes (paper §4.1-4.3, §5.2); fields and their sources: training/config.py.
# Every value here is the default of training/config.py unless it says otherwise.
name: hmappo
suite: static              # the benchmark policy trains on static
seed: 0
num_envs: 16               # assumption: environments of the run, split over the workers
workers: 2                 # one training process per core here: 1.51x one process (bench/bench_train.py --workers 1,2)
rollout_steps: 200         # paper §5.2
total_updates: 300         # assumption: ~1M env steps
seq_len: 20                # paper §5.2
epochs: 3                  # paper §4.3
num_minibatches: 4         # assumption
gamma: 0.99                # paper §4.3
gae_lambda: 0.95           # paper §4.3
clip: 0.2                  # paper §4.3
entropy_coef: 0.01         # assumption (Table 10 missing)
max_grad_norm: 0.5         # paper §5.2
lr_actor: 3.0e-4           # paper §5.2
lr_critic: 3.0e-4          # paper §5.2 (separate optimiser)
lr_final: 1.0e-5           # paper §5.2: cosine
old_policy: hard           # standard PPO; the paper's soft update: old_policy: soft, tau: 0.001
tau: 0.001                 # paper Algorithm A1
value_norm: true           # MAPPO ValueNorm per level (docs/training.md)
reward_clip: {cca: 10.0, ba: 10.0}   # assumption: per-step cap, 10x the initial aggregate intensity (runaway fires)
actors: per_agent          # paper §4.1: each agent its own actor
critics: shared            # paper §4.2: one critic per level
actor: {hidden: 256, layers: 2, fc: [128, 64], channels: 32, vector_hidden: 64, core: lstm}   # paper §4.1
critic: {hidden: 512, layers: 2, fc: [256, 128, 64], core: lstm}                              # paper §4.1
validation: {seeds: [10000, 10019], every_updates: 10, max_steps: 0}   # validation seeds (docs/assumptions.md)
checkpoint_every: 10
torch_threads: 1           # per worker (the update phase; collection uses 1): two workers x 1 = the cores here
