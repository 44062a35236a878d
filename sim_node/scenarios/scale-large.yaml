# Scale suite, large (paper §5.6, Table 14 missing): assumed 250 km, 5 bases, 20 UAVs, 30 hotspots
# (beyond the agents' 20 hotspot slots; the 450 km sortie range binds for distant bases).
name: scale-large
map:
  side_km: 250
uav:
  per_base: [4, 4, 4, 4, 4]
hotspots:
  initial: 30
fire:
  spread: false
