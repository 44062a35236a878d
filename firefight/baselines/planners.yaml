# Settings of the planning baselines (GA and the optimiser): every constant once, with its source.
# "paper §5.3" = the Drones 2026 paper's text; "ours" = our choice, reasoning in docs/assumptions.md,
# 'The GA' and 'The optimiser'. The scenario's own constants (speeds, fuel, drop rule) come from the
# scenario file, never from here.

ga:
  genes_per_uav: 10         # paper §5.3: chromosome N x L, L = 10 (0 = no task)
  population: 100           # paper §5.3
  tournament: 5             # paper §5.3: tournament selection, size 5
  crossover_prob: 0.8       # paper §5.3: single-point crossover
  mutation_prob: 0.05       # paper §5.3: random mutation; per gene (ours: the text does not say per what)
  generations: 500          # paper §5.3
  elites: 2                 # ours: the text is silent; without elitism the best plan found is much worse
  decision_steps: 6         # paper §5.3: rerun every 1 min (6 steps of 10 s)
  plan_horizon_min: 120     # ours: J of a plan is counted over this window; longer than any good static completion
  warm_start: false         # ours: seed the population with the previous minute's plan (chosen on calibration seeds)

# The reduced-generation GA for CI and `firefight calibrate --runs 2`; reported as method `ga_reduced`.
ga_reduced:
  generations: 25           # ours: 1/20 of the paper's budget, so a CI episode takes seconds

optimizer:
  decision_steps: 6                 # ours: re-solved every minute, like the paper's baselines
  solver_solutions: 100             # ours: OR-Tools solutions per solve (a fixed budget, so deterministic)
  solver_branches: 100000           # ours: search branches per solve, a backstop where few solutions exist: 15x the most a solve took on calibration seeds (docs/assumptions.md)
  max_visits_per_hotspot: 3         # ours: the plan is re-solved every minute; later drops on a hotspot are planned then
  skip_penalty_j_per_priority: 100  # ours: J a skipped drop costs per priority point (1..10), on top of serving it at the horizon
  plan_horizon_min: 120             # ours: as the GA's
