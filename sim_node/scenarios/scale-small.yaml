# Scale suite, small (paper §5.6, Table 14 missing): assumed 60 km, 2 bases, 6 UAVs, 5 hotspots.
name: scale-small
map:
  side_km: 60
uav:
  per_base: [3, 3]
hotspots:
  initial: 5
fire:
  spread: false
