# Dynamic suite, low intensity (paper §5.5, Table 12 missing; values: docs/assumptions.md, 'Suites').
name: dynamic-low
hotspots:
  arrival_interval_min: 20      # assumed: the other intervals of the paper's Fig. 6
uav:
  failure_prob_per_10min: 0.01    # assumed
wind:
  mean_mps: 5                  # assumed
  fluctuation_mps: 1           # assumed
