# Dynamic suite, low intensity (paper §5.5, Table 12 missing; values: docs/assumptions.md, 'Suites').
name: dynamic-low
hotspots:
  arrival_interval_min: 20      # assumed: the other intervals of the paper's Fig. 6
uav:
  failure_prob_per_10min: 0.01    # assumed
wind:
  mean_mps: 5                  # paper §5.1.2: the prevailing Force 3 (3.4-5.4 m/s), as in static
  fluctuation_mps: 1           # paper §5.5: "wind-speed fluctuations ... according to the specified intensity"; +-1 m/s assumed
