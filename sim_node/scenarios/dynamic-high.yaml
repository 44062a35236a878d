# Dynamic suite, high intensity (paper §5.5, Table 12 missing; values: docs/assumptions.md, 'Suites').
name: dynamic-high
hotspots:
  arrival_interval_min: 10      # paper §5.5: every 10 min
uav:
  failure_prob_per_10min: 0.04    # assumed
wind:
  mean_mps: 8                  # assumed
  fluctuation_mps: 3           # assumed
time:
  step_limit_min: 500           # paper §5.5: limit extended to 500 min
