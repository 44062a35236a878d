"""Separation (docs/simulator.md, 'Separation'): conflicts counted once per encounter from the
straight pieces UAVs fly within a step, exposure in pair-seconds, and the rules that keep UAVs
apart at shared sites: holding slots at sources and hotspots, staggered take-offs. Every expected
number is worked out by hand from the geometry (speed 500 km/h: 1.389 km per 10 s step)."""

import math

import numpy as np
import pytest

from sim_node import core as C
from sim_node.metrics import episode_metrics
from simkit import STEP_KM, layout, sim_on, step, tiny

V_KM_S = STEP_KM / 10.0  # cruise speed, km per second


def airborne(sim, i, x, y, waypoints=()):
    """Put UAV i in the air at (x, y): flying through `waypoints` (a running goto_water), or
    holding there (the same macro-action done) when there are none."""
    sim.uf[0, i, C.UX], sim.uf[0, i, C.UY] = x, y
    sim.ui[0, i, C.AT_BASE] = 0
    sim.ui[0, i, C.TASK], sim.ui[0, i, C.TARGET] = C.GOTO_WATER, 0
    sim.ui[0, i, C.DONE] = 0 if waypoints else 1
    for w, (wx, wy) in enumerate(waypoints):
        sim.wp[0, i, w] = wx, wy
    sim.ui[0, i, C.WP_N], sim.ui[0, i, C.WP_I] = len(waypoints), 0


def two_uavs(tmp_path, **sections):
    sc = tiny(tmp_path, n_uav=2, **sections)
    return sim_on(sc, layout(sc, [[0, 0]], [[90, 90]], [[90, 10]], [3000.0]))


def test_a_crossing_between_two_samples_counts_once(tmp_path):
    """Head-on on parallel lines 0.3 km apart: 1.389 km apart at both ends of the step (a check at
    the samples sees nothing), 0.3 km apart at mid-step. One conflict; within 1 km while the gap
    along x is below sqrt(1 - 0.3^2) on either side, at the closing speed of 2v."""
    sim = two_uavs(tmp_path)
    half = STEP_KM / 2
    airborne(sim, 0, 50 - half, 50.0, [(80, 50.0)])
    airborne(sim, 1, 50 + half, 50.3, [(20, 50.3)])
    step(sim)
    ends = math.hypot(sim.uf[0, 0, C.UX] - sim.uf[0, 1, C.UX], sim.uf[0, 0, C.UY] - sim.uf[0, 1, C.UY])
    assert ends == pytest.approx(math.hypot(STEP_KM, 0.3))  # > 1 km at the end, as at the start
    for _ in range(5):  # they fly apart: still one encounter
        step(sim)
    m = episode_metrics(sim)
    assert m["separation_conflicts"] == 1
    assert m["separation_exposure_s"] == pytest.approx(2 * math.sqrt(1 - 0.3 ** 2) / (2 * V_KM_S))
    assert m["separation_min_km"] == pytest.approx(0.3)
    assert sim.sep.pair_xy[0, 0, 1] == pytest.approx([50.0, 50.15])  # where it began: their midpoint


def test_a_turn_at_a_waypoint_within_the_step_is_followed(tmp_path):
    """UAV 0 flies east half a step to a waypoint W, then north; UAV 1 holds 0.806 km east and
    0.3 km south of W. The chord between UAV 0's step ends passes 1.27 km from it; its actual path
    comes within 0.86 km (at W): one encounter, within 1 km from x = 1.5 - sqrt(0.91) to W and on
    north until y = sqrt(1 - 0.806^2) - 0.3."""
    sim = two_uavs(tmp_path)
    half = STEP_KM / 2
    airborne(sim, 0, 0.0 + 10, 10.0, [(half + 10, 10.0), (half + 10, 30.0)])
    airborne(sim, 1, 11.5, 9.7)
    step(sim)
    step(sim)
    m = episode_metrics(sim)
    dx = 11.5 - (half + 10)
    east = half - (1.5 - math.sqrt(1 - 0.3 ** 2))   # km flown within 1 km before W
    north = math.sqrt(1 - dx ** 2) - 0.3              # and after it
    assert m["separation_conflicts"] == 1
    assert m["separation_exposure_s"] == pytest.approx((east + north) / V_KM_S)
    assert m["separation_min_km"] == pytest.approx(math.hypot(dx, 0.3))


def test_an_encounter_over_several_steps_counts_once_with_its_exposure(tmp_path):
    """Two UAVs holding 0.5 km apart for 4 steps (40 s), then UAV 1 flies straight away: 1 km apart
    after 0.5 km, 3.6 s. One encounter of 43.6 s. Flying back in, a second one begins."""
    sim = two_uavs(tmp_path)
    airborne(sim, 0, 50.0, 50.0)
    airborne(sim, 1, 50.5, 50.0)
    for _ in range(4):
        step(sim)
    assert episode_metrics(sim)["separation_conflicts"] == 1
    assert sim.sep.pair_in[0, 0, 1] == 1
    airborne(sim, 1, 50.5, 50.0, [(50.5 + 3 * STEP_KM, 50.0)])
    for _ in range(3):
        step(sim)
    m = episode_metrics(sim)
    assert m["separation_conflicts"] == 1
    assert m["separation_exposure_s"] == pytest.approx(40 + 0.5 / V_KM_S)
    assert sim.sep.pair_in[0, 0, 1] == 0
    airborne(sim, 1, sim.uf[0, 1, C.UX], 50.0, [(50.5, 50.0)])
    for _ in range(3):
        step(sim)
    assert episode_metrics(sim)["separation_conflicts"] == 2


def test_a_landing_ends_the_encounter_and_ground_is_not_airborne(tmp_path):
    """Two UAVs flying home together 0.2 km apart: one encounter until they land, none after (two
    landed UAVs at one base share a point but are not airborne)."""
    sc = tiny(tmp_path, n_uav=2)
    sim = sim_on(sc, layout(sc, [[0, 0]], [[90, 90]], [[90, 10]], [3000.0]))
    for i, y in ((0, 0.0), (1, 0.2)):
        airborne(sim, i, 2 * STEP_KM, y, [(0.0, 0.0)])
        sim.ui[0, i, C.TASK], sim.ui[0, i, C.TARGET] = C.RETURN, 0
    for _ in range(5):
        step(sim)
    m = episode_metrics(sim)
    assert m["landings"] == 2 and (sim.ui[0, :, C.AT_BASE] == 1).all()
    assert m["separation_conflicts"] == 1
    assert sim.sep.pair_in[0, 0, 1] == 0
    # UAV 0 flies 2 steps (20 s); UAV 1's path is 0.2 km at most longer, and they are < 1 km apart
    # throughout: exposure = the time both are airborne = UAV 0's flight
    assert m["separation_exposure_s"] == pytest.approx(2 * STEP_KM / V_KM_S, rel=1e-9)


@pytest.mark.parametrize("spacing, conflicts", [(1.1, 0), (0.0, 1)])
def test_two_uavs_in_separate_holding_slots_of_a_source_do_not_conflict(tmp_path, spacing, conflicts):
    """Two UAVs come to one source from the east and the west, scoop and hold there. With slots
    each takes the free slot nearest to it (opposite sides of the ring, 2R apart) and there is no
    conflict; without slots both scoop at the source point itself: one encounter that lasts."""
    sc = tiny(tmp_path, n_uav=2, safety={"slot_spacing_km": spacing})
    sim = sim_on(sc, layout(sc, [[0, 0]], [[50, 50]], [[90, 10]], [3000.0]))
    for i, x in ((0, 40.0), (1, 60.0)):
        sim.uf[0, i, C.UX], sim.uf[0, i, C.UY] = x, 50.0
        sim.ui[0, i, C.AT_BASE] = 0
    step(sim, (C.GOTO_WATER, 0), (C.GOTO_WATER, 0))
    while (sim.ui[0, :, C.AT_SOURCE] < 0).any():
        step(sim)
    step(sim, C.SCOOP, C.SCOOP)
    for _ in range(10):
        step(sim)
    assert (sim.uf[0, :, C.WATER] == 3000.0).all()
    m = episode_metrics(sim)
    assert m["separation_conflicts"] == conflicts
    apart = math.hypot(*(sim.uf[0, 0, :2] - sim.uf[0, 1, :2]))
    if spacing:
        radius = sim.params[C.P_SRC_RING_KM]
        assert radius == pytest.approx(spacing / 2)  # 2 slots on the ring: a diameter of `spacing`
        assert sim.ui[0, 0, C.SLOT] != sim.ui[0, 1, C.SLOT]
        assert apart == pytest.approx(2 * radius)
        assert sim.uf[0, 0, C.UX] < 50 < sim.uf[0, 1, C.UX]  # each on its own side
        assert m["separation_exposure_s"] == 0.0
    else:
        assert apart == 0.0 and m["separation_exposure_s"] > 100


def test_ring_slots_are_spaced_and_the_centre_is_the_hotspot_point():
    for n, centre in ((10, False), (20, False), (6, False), (3, True), (9, True)):
        off, radius = C.slot_offsets(n, 1.1, centre)
        gaps = np.hypot(*(off[:, None] - off[None]).transpose(2, 0, 1)) + np.eye(n) * 99
        assert gaps.min() >= 1.1 - 1e-12, (n, centre)
        assert np.hypot(off[:, 0], off[:, 1]).max() == pytest.approx(radius)
        assert (off[0] == 0).all() == centre


def test_two_uavs_on_one_hotspot_drop_from_separate_slots(tmp_path):
    """With two UAVs allowed on a hotspot, the second takes the ring slot 1.1 km off it, and both
    drops count on the hotspot; no conflict. The same flights without slots conflict."""
    for spacing, conflicts in ((1.1, 0), (0.0, 1)):
        sc = tiny(tmp_path, n_uav=2, hotspots={"max_uavs_per_hotspot": 2},
                  safety={"slot_spacing_km": spacing})
        sim = sim_on(sc, layout(sc, [[0, 0]], [[90, 90]], [[50, 50]], [4000.0]))
        for i, y in ((0, 45.0), (1, 55.0)):
            sim.uf[0, i, C.UX], sim.uf[0, i, C.UY] = 50.0, y
            sim.ui[0, i, C.AT_BASE] = 0
            sim.uf[0, i, C.WATER] = 1000.0
        step(sim, (C.GOTO_HOTSPOT, 0), (C.GOTO_HOTSPOT, 0))
        while (sim.ui[0, :, C.AT_HOT] < 0).any():
            step(sim)
        step(sim, C.DROP, C.DROP)
        assert sim.hf[0, 0, C.INTENSITY] == pytest.approx(4000 - 2 * 0.8 * 1000)
        assert episode_metrics(sim)["separation_conflicts"] == conflicts
        if spacing:
            assert sorted(sim.ui[0, :, C.SLOT]) == [0, 1]
            assert math.hypot(*(sim.uf[0, 0, :2] - sim.uf[0, 1, :2])) == pytest.approx(1.1)


def test_the_fuel_rule_counts_the_ring_there_and_back(tmp_path):
    """A source 30 km away with a ring of radius R: goto_water needs e_f (30 + 2R + 30) above the
    reserve; 0.5 kg less is refused."""
    sc = tiny(tmp_path, n_uav=3)
    sim = sim_on(sc, layout(sc, [[0, 0]], [[30, 0]], [[90, 10]], [3000.0]))
    radius = sim.params[C.P_SRC_RING_KM]
    assert radius == pytest.approx(1.1 / (2 * math.sin(math.pi / 3)))  # 3 slots: a triangle of side 1.1
    need = 6 * (30 + 2 * radius + 30)
    sim.uf[0, 0, C.FUEL] = 300 + need - 0.5
    assert step(sim, (C.GOTO_WATER, 0))[0] == C.R_FUEL
    sim.uf[0, 0, C.FUEL] = 300 + need
    assert step(sim, (C.GOTO_WATER, 0))[0] == C.ACCEPTED


def test_departures_are_staggered_one_per_base_per_step_first_come_first_served(tmp_path):
    """UAVs 1 and 2 are sent at step 0, UAV 0 at step 1: they take off in that order, one per step,
    the others waiting on the ground (status waiting_takeoff, no fuel burnt); in flight each is one
    step's flight (1.389 km > D_safe) behind the one before, so no conflict."""
    sc = tiny(tmp_path, n_uav=3)
    sim = sim_on(sc, layout(sc, [[0, 0]], [[40, 0]], [[90, 10]], [3000.0]))
    up = []
    step(sim, None, (C.GOTO_WATER, 0), (C.GOTO_WATER, 0))
    up.append((sim.ui[0, :, C.AT_BASE] == 0).tolist())
    assert [C.STATUS_NAMES[s] for s in sim.ui[0, :, C.STATUS]] == ["standby", "to_water", "waiting_takeoff"]
    step(sim, (C.GOTO_WATER, 0))
    up.append((sim.ui[0, :, C.AT_BASE] == 0).tolist())
    assert C.STATUS_NAMES[sim.ui[0, 0, C.STATUS]] == "waiting_takeoff"
    assert sim.uf[0, 0, C.FUEL] == 3000.0 and sim.uf[0, 2, C.FUEL] == pytest.approx(3000 - 6 * STEP_KM)
    step(sim)
    up.append((sim.ui[0, :, C.AT_BASE] == 0).tolist())
    assert up == [[False, True, False], [False, True, True], [True, True, True]]
    for _ in range(4):
        step(sim)
    gap = lambda i, j: math.hypot(*(sim.uf[0, i, :2] - sim.uf[0, j, :2]))  # noqa: E731
    # each is bound for its own slot on the ring (0.64 km off the source): their paths part by a
    # fraction of a degree, so one step's flight behind is at least 1.389 km behind
    assert STEP_KM - 1e-9 <= gap(1, 2) < STEP_KM + 0.05 and STEP_KM - 1e-9 <= gap(2, 0) < STEP_KM + 0.05
    assert sim.uf[0, 0, C.FUEL] == pytest.approx(3000 - 6 * 5 * STEP_KM)  # 5 steps flown of 7
    assert episode_metrics(sim)["separation_conflicts"] == 0


@pytest.mark.parametrize("limit, conflicts", [(1, 0), (2, 1), (0, 3)])
def test_without_staggering_uavs_of_one_base_fly_together(tmp_path, limit, conflicts):
    """Three UAVs of one base sent to one source at once: with one take-off per step none conflict;
    with two per step the first two fly the same path together (one encounter); with no limit all
    three pairs do."""
    sc = tiny(tmp_path, n_uav=3, safety={"takeoffs_per_base_per_step": limit})
    sim = sim_on(sc, layout(sc, [[0, 0]], [[40, 0]], [[90, 10]], [3000.0]))
    step(sim, (C.GOTO_WATER, 0), (C.GOTO_WATER, 0), (C.GOTO_WATER, 0))
    for _ in range(6):
        step(sim)
    assert episode_metrics(sim)["separation_conflicts"] == conflicts



def test_the_sweep_finds_every_pair_that_all_pairs_would(tmp_path):
    """`_count_separation` prunes pairs by sorting the tracks' boxes along x; on random tracks of
    many UAVs packed into a few km (some on the ground, some in encounters from the last step) its
    counts, exposure, closest approach and per-pair state equal those of every pair checked."""
    sc = tiny(tmp_path, n_uav=16)
    sim = sim_on(sc, layout(sc, [[0, 0]], [[50, 50]], [[90, 10]], [3000.0]))
    sep, prm, n = sim.sep, sim.params, 16
    sep2, dt = prm[C.P_SEP] ** 2, prm[C.P_DT]
    rng = np.random.default_rng(7)
    for trial in range(200):
        was = np.triu(rng.integers(0, 2, (n, n)), 1)
        sep.pair_in[0] = was
        for i in range(n):
            k = int(rng.integers(1, 5))
            t = np.sort(rng.uniform(0, dt, k - 1))
            xy = np.cumsum(rng.uniform(-1.0, 1.0, (k, 2)), axis=0) + rng.uniform(0, 6, 2)
            sep.track[0, i, :k, 0] = np.concatenate([[0.0], t])
            sep.track[0, i, :k, 1:] = xy
            sep.track_n[0, i] = k
            sep.air_to[0, i] = rng.choice([-1.0, dt, rng.uniform(0, dt)])
        sim.ef[0, C.SEP_EXPOSURE_S], sim.ef[0, C.SEP_MIN_KM], sim.ei[0, C.SEP_CONFLICTS] = 0.0, np.inf, 0
        C._count_separation(0, prm, sim.ef, sim.ei, sim.so, sim.sof, sep, n, np.zeros((n, 4)),
                            np.zeros(n, np.int64), np.zeros((n, n), np.int64))
        conflicts, exposure, dmin, pair_in = 0, 0.0, math.inf, np.zeros((n, n), np.int64)
        for i in range(n):
            for j in range(i + 1, n):
                t_end = min(sep.air_to[0, i], sep.air_to[0, j])
                if t_end < 0:
                    continue
                new, e, d2, inside, _, _ = C.pair_conflicts(sep.track[0, i], sep.track_n[0, i],
                                                            sep.track[0, j], sep.track_n[0, j],
                                                            t_end, sep2, was[i, j] != 0)
                conflicts += new
                exposure += e
                dmin = min(dmin, math.sqrt(d2))
                pair_in[i, j] = inside and t_end >= dt
        assert sim.ei[0, C.SEP_CONFLICTS] == conflicts, trial
        assert sim.ef[0, C.SEP_EXPOSURE_S] == exposure, trial  # summed in the same pair order
        assert sim.ef[0, C.SEP_MIN_KM] == dmin, trial
        assert (sep.pair_in[0] == pair_in).all(), trial


def test_a_hotspot_has_a_holding_slot_for_each_uav_that_may_hold_it(tmp_path):
    """Fixed rule: max_uavs_per_hotspot slots. By intensity: the limit at the largest start or
    arrival intensity, ceil((4200 - 100) / (0.8 x 3000)) = 2. Slots off: none."""
    assert C.hotspot_slots(tiny(tmp_path, hotspots={"max_uavs_per_hotspot": 3})) == 3
    assert C.hotspot_slots(tiny(tmp_path, n_uav=4, hotspots={"uavs_per_hotspot_rule": "by_intensity"})) == 2
    assert C.hotspot_slots(tiny(tmp_path, safety={"slot_spacing_km": 0.0})) == 0
