# Dynamic suite, high intensity (paper §5.5, Table 12 missing; values: docs/assumptions.md, 'Suites').
name: dynamic-high
hotspots:
  arrival_interval_min: 10      # paper §5.5: every 10 min
uav:
  failure_prob_per_10min: 0.04    # assumed
wind:
  mean_mps: 5                  # paper §5.1.2: the prevailing Force 3 (3.4-5.4 m/s), as in static
  fluctuation_mps: 3           # paper §5.5: "wind-speed fluctuations ... according to the specified intensity"; +-3 m/s assumed
time:
  step_limit_min: 500           # paper §5.5: limit extended to 500 min
