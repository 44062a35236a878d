# The three decision levels: capacities, decision intervals, normalisation and rewards.
# "paper §x" = the Drones 2026 paper; "assumed" = ours (docs/spaces.md gives the reasoning).
# A scenario with more bases or UAVs than these capacities needs its own block under `by_suite`.

intervals:
  cca_steps: 6          # paper §3.1: CCA every 60 s
  ba_steps: 2           # paper §3.1: BA every 20 s
  ua_steps: 1           # paper §3.1: UA every 10 s
  summary_steps: 6      # paper §3.3.1: BA summaries to the CCA every 60 s

capacities:             # paper §3.2: 165 = 4K+3M+N(M+3)+3S+1, 78 = 4Kj+5Nj+3Sj+3, 29 = 3+8+4Su+3J
  hotspots: 20          # K (forced by 165 and 60 = K x M)
  bases: 3              # M
  uavs: 10              # N
  sources: 5            # S
  ba_hotspots: 10       # K_j (assumed: (7,7,4) and (4,10,3) also solve 78 and 14)
  ba_uavs: 4            # N_j
  ba_sources: 5         # S_j
  ua_sources: 3         # S_u (the only solution of 29 with J = 2)
  ua_neighbours: 2      # J
  ua_source_head: 5     # paper §3.2.3: 5 + S = 10 action outputs; only the S_u observed are selectable
  flat_hotspots: 10     # paper §5.3: 40 global hotspot features = 10 slots x 4 (assumed split)
  flat_sources: 5       # paper §5.3: 15 global water features = 5 slots x 3
  flat_hotspot_head: 5  # assumed: Flat MAPPO's second head picks among the first 5 hotspot slots

by_suite:
  scale-large:
    bases: 5
    uavs: 20

normalisation:
  intensity: 4200       # assumed: I / max initial intensity (paper §3.2: not strictly in [0, 1])

rewards:
  cca:
    w_fire: 1.0         # paper §3.5
    w_time: 0.1         # paper §3.5
    w_balance: 0.5      # paper §3.5
    fire_scale: 1.0     # assumed: sum I divided by the initial aggregate intensity (O(1))
    time_unit_s: 60     # assumed: dt in minutes (1/6 per step)
  ba:
    alpha: 0.4          # paper §3.5 (A5 sets 0)
    w_comp: 0.5         # paper §3.5
    w_idle: 0.2         # paper §3.5
    comp_scale: 2400    # assumed: intensity reduction in units of one full drop (eta x C_max)
  ua:
    drop: 100           # paper §3.5
    scoop: 20           # paper §3.5
    fuel_per_kg: 0.001  # paper §3.5 (c_f)
    time_per_s: 0.01    # paper §3.5 (c_t), while airborne
    low_fuel: -50       # paper §3.5, once per crossing (assumed)
    nofly: -1000        # paper §3.5, replaces low_fuel in the same step
    progress_per_km: 1  # paper §3.5, as a potential difference (assumed)
    scale: 0.01         # assumed: a drop is worth +1
