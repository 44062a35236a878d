# FireFightSim base scenario: every constant once, with its source.
# "paper §x" = the Drones 2026 paper (CITATION.cff); "assumed" = ours, reasoning in docs/assumptions.md.
# A suite file (static.yaml, ...) holds only what that suite changes; a user file may do the same
# with `extends: static` (or any suite name, or a path).

time:
  dt_s: 10                      # paper §3.1: simulation step = UA decision interval
  step_limit_min: 200           # assumed: 500 min is the text's for dynamic-high only

map:
  side_km: 100                  # paper §5.1.2: 100 km x 100 km airspace
  cell_m: 100                   # paper §5.1.3: 100 m resolution (D_safe = 10 cells)
  reference_side_km: 100        # assumed: on other map sizes every layout distance scales by side/100

uav:
  per_base: [4, 3, 3]           # assumed: 10 UAVs (paper §5.1.2) split over 3 bases
  water_capacity_kg: 3000       # paper §2.4 (C_max)
  fuel_capacity_kg: 3000        # paper §5.1.3 (F_max)
  fuel_per_km_kg: 6             # paper §5.1.3 (e_f)
  fuel_reserve_kg: 300          # paper §2.4 (F_reserve, 10% = 50 km)
  cruise_speed_kmh: 500         # assumed: the text's demo (26 drops by 19.7 min) needs ~500 km/h
  scoop_rate_kg_s: 150          # assumed: a full 3000 kg tank in 20 s
  failure_prob_per_10min: 0.0   # paper §5.5: none in static and scale suites
  repair_min: 30                # assumed: unavailable this long after landing from a failure

bases:
  min_pairwise_km: 35           # paper §5.1.2
  nearest_to_fire_min_km: 25    # paper §5.1.2: core fire area to nearest base >= 25 km
  farthest_to_fire_min_km: 80   # paper §5.1.2: to the farthest base > 80 km

water:
  count: 3                      # paper §5.1.2: three large fixed water-scooping sites
  quality: [0.6, 1.0]           # assumed: "large" sites read as usable; uniform
  quality_threshold: 0.6        # paper §2.4 (Q_thresh)
  base_distance_km: [20, 60]    # paper §5.1.2: "base-to-water-source distances range from 20 to 60 km"
  base_distance_rule: base_nearest  # reading chosen on calibration seeds (docs/calibration.md): every_pair | base_nearest | source_nearest
  fire_distance_km: [0, 75]     # paper §5.1.2: "maximum distance between a fire area and a water source reaches 75 km"; reading (calibration): [0, 75] a bound, [70, 75] attained

hotspots:
  initial: 8                    # paper §5.1.2
  intensity_initial: [2200, 4200]   # paper §5.1.3; uniform (assumed)
  intensity_arrival: [2200, 4000]   # paper §5.5; uniform (assumed)
  priority: [1, 10]             # paper §2.1; uniform integer (assumed)
  safe_intensity: 100           # paper §2.3 (I_safe)
  fire_front_km: [5.5, 6.0]     # paper §5.1.2: total fire-front length
  fire_core_region_km: [[20, 50], [50, 80]]  # assumed: x and y ranges, "north-west of the map centre" (y = north)
  arrival_radius_km: 10         # assumed: new hotspots appear within 10 km of the initial fire core
  arrival_interval_min: 0       # paper §5.5; 0 = no new hotspots
  slot_capacity: 20             # paper §5.5: "an unused fixed-capacity hotspot slot is activated"; K = 20 slots (paper §3.2)
  max_uavs_per_hotspot: 1       # paper §2.4: "normally at most one UAV is assigned to a hotspot at a time"
  uavs_per_hotspot_rule: fixed  # reading (calibration): fixed (max_uavs_per_hotspot) | by_intensity (the drops it still needs)
  injected_capacity: 10         # assumed: identities kept free for fires a user injects (never used otherwise)

fire:
  spread: true                  # paper §2.4: on in static and dynamic suites
  p_base: 0.05                  # paper §2.4 spread probability
  p_wind_per_mps: 0.02          # paper §2.4
  p_slope: 0.01                 # paper §2.4 (times clip(slope/90, 0, 1))
  p_max: 0.35                   # paper §2.4 outer clip
  growth: 1.05                  # paper §2.4: I *= 1.05 on spread
  burn_km2: 0.01                # paper §2.4: B += 0.01 km^2 on spread
  slope_deg: 0                  # paper §5.4/§5.5/§5.6: slope 0 in every suite
  drop_effectiveness: 0.8       # paper §2.4 (eta)

wind:
  mean_mps: 5                   # paper §5.4: 5 m/s
  fluctuation_mps: 0            # assumed: +-1/2/3 m/s in the dynamic suites, zero-mean uniform
  change_min: 1                 # assumed: the fluctuation is redrawn once a minute
  direction_deg: 225            # paper §5.1.2: south-westerly (blowing from 225 deg)
  direction_jitter_deg: 20      # assumed: "random wind-direction disturbances"; not used by spread

events:
  new_hotspot_intensity: 3000   # paper §2.4 (I_replan)
  low_fuel_ratio: 0.20          # paper §2.4 (rho_F)
  spread_growth_ratio: 0.10     # assumed: spread-driven aggregate growth > 10% ...
  spread_growth_window_min: 1   # assumed: ... over the last minute

nofly:
  zones: 4                      # assumed: "mountainous no-fly zones" (paper §5.1.2)
  zone_radius_km: [3, 7]        # assumed: convex polygons of this circumradius
  ravines: 2                    # assumed: "ravine obstacles"
  ravine_length_km: [8, 16]     # assumed
  ravine_width_km: [0.6, 1.2]   # assumed
  near_fire_km: [8, 35]         # assumed: obstacles lie this far from the fire core, between it and the sites
  site_clearance_km: 2          # assumed: no obstacle within this of a base, source or hotspot

safety:
  separation_km: 1              # paper §2.4 (D_safe); counted per encounter (docs/assumptions.md, 'Separation')
  takeoffs_per_base_per_step: 1 # assumed: staggered departures; one step's flight (1.39 km) > D_safe; 0 = no limit
  slot_spacing_km: 1.1          # assumed: holding slots at sources and hotspots, D_safe + 10 %; 0 = no slots

objective:
  w_time: 0.4                   # paper §2.3 (AHP weights)
  w_fire: 0.4
  w_cost: 0.2
