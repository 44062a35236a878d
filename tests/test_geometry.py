"""Planned paths are shortest and never enter a no-fly cell; direct flight counts each entry."""

import math

import numpy as np
import pytest

from firefight.baselines.reference import ReferencePolicy
from sim_node import geometry
from sim_node.episode import run_episode
from sim_node.layout import build_airspace, sample_layout
from sim_node.scenario import load_scenario

SQUARE = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]) + 5.0  # CCW, centred (5, 5)


def test_path_around_a_square_is_the_taut_string():
    air = build_airspace([SQUARE], 1, 0.1)
    length, wp = air.path((2.0, 5.0), (8.0, 5.0))
    # around the inflated corners (4.9, 6.1)/(6.1, 6.1) or their mirror images below
    expected = 2 * math.hypot(1.9, 1.1) + 2.2
    assert length == pytest.approx(expected, rel=1e-9)
    assert len(wp) == 3 and tuple(wp[-1]) == (8.0, 5.0)
    assert length == pytest.approx(sum(np.linalg.norm(np.diff(np.vstack([[2, 5], wp]), axis=0), axis=1)))


def test_clear_line_is_direct_and_blocked_diagonal_is_not():
    air = build_airspace([SQUARE], 1, 0.1)
    length, wp = air.path((2.0, 8.0), (8.0, 8.0))
    assert length == pytest.approx(6.0) and len(wp) == 1
    assert not geometry.segment_clear(2.0, 2.0, 8.0, 8.0, air.inflated, air.poly_n, air.n_poly)
    assert geometry.segment_clear(4.9, 6.1, 6.1, 6.1, air.inflated, air.poly_n, air.n_poly)  # along an edge


def test_two_obstacles_take_the_gap_when_shorter():
    left = SQUARE - [0.0, 1.6]   # spans y 2.4..4.4
    right = SQUARE + [0.0, 1.6]  # spans y 5.6..7.6: a gap at y 4.4..5.6
    air = build_airspace([left, right], 2, 0.1)
    length, _ = air.path((2.0, 5.0), (8.0, 5.0))
    assert length == pytest.approx(6.0)  # straight through the 1.2 km gap (1.0 after inflation)
    wide = build_airspace([SQUARE - [0, 0.9], SQUARE + [0, 0.9]], 2, 0.1)  # overlapping: a wall
    length, wp = wide.path((2.0, 5.0), (8.0, 5.0))
    assert length == pytest.approx(2 * math.hypot(1.9, 2.0) + 2.2, rel=1e-9)


def _walk_entries(raster, cell, start, wp):
    entries, inside, pos = 0, False, start
    for p in wp:
        e, inside = geometry.count_nofly_entries(raster, cell, pos[0], pos[1], p[0], p[1], inside)
        entries += e
        pos = p
    return entries


@pytest.mark.parametrize("seed", range(4))
def test_planned_paths_never_enter_a_nofly_cell(seed):
    sc = load_scenario("static")
    lay = sample_layout(sc, seed)
    air = lay.airspace
    cell = sc.map.cell_m / 1000
    raster = np.zeros((1000, 1000), np.uint8)
    geometry.rasterize(air.polys, air.poly_n, air.n_poly, cell, raster)
    assert raster.sum() > 1000  # the zones are really there
    gen = np.random.default_rng(seed)
    sites = np.concatenate([lay.bases, lay.sources, lay.hotspots])
    checked = crossing = 0
    for _ in range(200):
        a, b = sites[gen.integers(len(sites))], gen.uniform(0, 100, size=2)
        if geometry.raster_at(raster, cell, b[0], b[1]):
            continue
        if any(geometry.point_polygon_distance(b[0], b[1], p, len(p)) < 0.1 for p in lay.polygons):
            continue
        length, wp = air.path(a, b)
        if not np.isfinite(length):
            continue
        checked += 1
        assert _walk_entries(raster, cell, a, wp) == 0
        assert length >= np.linalg.norm(b - a) - 1e-9
        crossing += _walk_entries(raster, cell, a, [b]) > 0
    assert checked > 100 and crossing > 5  # many of these straight lines would have crossed a zone


def test_direct_flight_counts_each_entry():
    raster = np.zeros((100, 100), np.uint8)
    raster[40:60, 40:60] = 1  # a 2 km square at 100 m cells
    cell = 0.1
    assert geometry.count_nofly_entries(raster, cell, 1.0, 5.0, 9.0, 5.0, False) == (1, False)
    assert geometry.count_nofly_entries(raster, cell, 1.0, 5.0, 5.0, 5.0, False) == (1, True)
    assert geometry.count_nofly_entries(raster, cell, 5.0, 5.0, 9.0, 5.0, True) == (0, False)
    assert geometry.count_nofly_entries(raster, cell, 1.0, 1.0, 9.0, 1.0, False) == (0, False)


def test_reference_runs_planned_clean_and_direct_counts_nofly_entries():
    sc = load_scenario("static")

    class Direct(ReferencePolicy):
        flight_mode = "direct"

    planned = [run_episode(sc, s, ReferencePolicy()).metrics for s in range(4)]
    direct = [run_episode(sc, s, Direct()).metrics for s in range(4)]
    assert all(m["nofly_entries"] == 0 for m in planned)
    assert sum(m["nofly_entries"] for m in direct) > 0
    assert all(m["flight_mode"] == "direct" for m in direct)
    # flying straight through is shorter: less fuel per drop on the same instances
    assert sum(m["fuel_t"] / m["drops"] for m in direct) < sum(m["fuel_t"] / m["drops"] for m in planned)
