"""Every suite loads, its layouts obey the distance rules and do not depend on the CPU's BLAS
kernel, and broken files name the field."""

import hashlib
import os
import subprocess
import sys

import numpy as np
import pytest

from sim_node.layout import sample_layout
from sim_node.scenario import SUITES, ScenarioError, load_scenario


@pytest.mark.parametrize("suite", SUITES)
def test_every_suite_loads_and_samples_valid_layouts(suite):
    sc = load_scenario(suite)
    assert sc.name == suite
    k = sc.scale
    for seed in range(3):
        lay = sample_layout(sc, seed)
        side = sc.map.side_km
        assert len(lay.bases) == sc.n_bases and len(lay.sources) == sc.water.count
        on_edge = np.isclose(lay.bases, 0).any(1) | np.isclose(lay.bases, side).any(1)
        assert on_edge.all()
        if sc.n_bases > 1:
            pair = np.linalg.norm(lay.bases[:, None] - lay.bases[None], axis=2)
            assert pair[~np.eye(sc.n_bases, dtype=bool)].min() >= 35 * k
        d_core = np.linalg.norm(lay.bases - lay.fire_core, axis=1)
        assert d_core.min() >= 25 * k and d_core.max() > 80 * k
        d_bw = np.linalg.norm(lay.bases[:, None] - lay.sources[None], axis=2)
        # docs/assumptions.md, 'Calibration readings': each base's nearest source 20-60 km away
        assert d_bw.min() >= 20 * k and d_bw.min(axis=1).max() <= 60 * k
        assert np.linalg.norm(lay.sources - lay.fire_core, axis=1).max() <= 75 * k
        n0 = sc.hotspots.initial
        assert len(lay.hotspots) == n0 + sc.n_arrivals
        assert (lay.intensity[:n0] >= 2200).all() and (lay.intensity[:n0] <= 4200).all()
        assert (lay.intensity[n0:] >= 2200).all() and (lay.intensity[n0:] <= 4000).all()
        assert (lay.priority >= 1).all() and (lay.priority <= 10).all()
        # north-west of the map centre
        assert lay.fire_core[0] < side / 2 and lay.fire_core[1] > side / 2


def _layout_digest(suites=("static", "scale-large"), seeds=range(20)) -> str:
    h = hashlib.sha256()
    for suite in suites:
        sc = load_scenario(suite)
        for seed in seeds:
            lay = sample_layout(sc, seed)
            for a in (lay.bases, lay.sources, lay.hotspots, *lay.polygons):
                h.update(np.ascontiguousarray(a, np.float64).tobytes())
    return h.hexdigest()


def test_layouts_do_not_depend_on_the_blas_kernel():
    """OpenBLAS picks its kernel by CPU and the kernels round differently; a no-fly vertex 1 ulp
    off changes the episode, so the regression hashes held on one CPU family only while a zone's
    rotation was a matrix product (seed 3 of `static` here). Forcing another kernel must give the
    same layouts bit for bit."""
    code = "from tests.test_scenarios import _layout_digest; print(_layout_digest())"
    env = dict(os.environ, OPENBLAS_CORETYPE="Nehalem")
    other = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
                           cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    assert other.stdout.strip() == _layout_digest()


def test_suite_values():
    assert load_scenario("dynamic-high").step_limit == 3000
    assert load_scenario("dynamic-high").n_arrivals == 49  # every 10 min before 500 min
    assert load_scenario("dynamic-low").n_arrivals == 9
    assert load_scenario("static").n_arrivals == 0 and load_scenario("static").step_limit == 1200
    large = load_scenario("scale-large")
    assert (large.n_bases, large.n_uavs, large.hotspots.initial, large.map.side_km) == (5, 20, 30, 250)
    small = load_scenario("scale-small")
    assert (small.n_bases, small.n_uavs, small.hotspots.initial, small.map.side_km) == (2, 6, 5, 60)
    assert not load_scenario("scale-medium").fire.spread and load_scenario("static").fire.spread


def _write(tmp_path, text):
    p = tmp_path / "mine.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, expected", [
    ("extends: static\nuav:\n  cruise_speed: 300\n", "unknown key `uav.cruise_speed`"),
    ("extends: static\nfire:\n  eta: 0.8\n", "unknown key `fire.eta`"),
    ("extends: static\nflight:\n  mode: x\n", "unknown key `flight`"),
    ("extends: static\nuav:\n  cruise_speed_kmh: fast\n", "key `uav.cruise_speed_kmh`: Expected `float`"),
    ("extends: static\nwater:\n  quality_threshold: 1.5\n", "key `water.quality_threshold`: Expected `float` <= 1"),
    ("extends: static\nhotspots:\n  initial: 0\n", "key `hotspots.initial`: Expected `int` >= 1"),
    ("extends: static\nuav:\n  per_base: [4, 0]\n", "key `uav.per_base.1`: Expected `int` >= 1"),
    ("extends: static\nhotspots:\n  intensity_initial: [4200, 2200]\n", "key `hotspots.intensity_initial` must be [low, high]"),
    ("extends: nowhere.yaml\n", "cannot read"),
    ("uav: [1, 2\n", "not valid YAML"),
])
def test_broken_file_names_file_and_field(tmp_path, text, expected):
    path = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path=path)
    assert expected in str(err.value)
    if "nowhere" not in text:
        assert str(path) in str(err.value)


def test_user_file_overrides_only_what_it_sets(tmp_path):
    path = _write(tmp_path, "extends: dynamic-low\nname: mine\nwind:\n  mean_mps: 7\n")
    sc = load_scenario(path=path)
    assert sc.name == "mine" and sc.wind.mean_mps == 7
    assert sc.hotspots.arrival_interval_min == 20 and sc.uav.cruise_speed_kmh == 500


def test_unknown_suite():
    with pytest.raises(ScenarioError, match="unknown suite"):
        load_scenario("static-2")
