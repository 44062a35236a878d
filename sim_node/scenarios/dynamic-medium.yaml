# Dynamic suite, medium intensity (paper §5.5, Table 12 missing; values: docs/assumptions.md, 'Suites').
name: dynamic-medium
hotspots:
  arrival_interval_min: 15      # assumed: the other intervals of the paper's Fig. 6
uav:
  failure_prob_per_10min: 0.02    # assumed
wind:
  mean_mps: 6                  # assumed
  fluctuation_mps: 2           # assumed
