# Dynamic suite, medium intensity (paper §5.5, Table 12 missing; values: docs/assumptions.md, 'Suites').
name: dynamic-medium
hotspots:
  arrival_interval_min: 15      # assumed: the other intervals of the paper's Fig. 6
uav:
  failure_prob_per_10min: 0.02    # assumed
wind:
  mean_mps: 5                  # paper §5.1.2: the prevailing Force 3 (3.4-5.4 m/s), as in static
  fluctuation_mps: 2           # paper §5.5: "wind-speed fluctuations ... according to the specified intensity"; +-2 m/s assumed
