"""Same seed, same episode; batched == single; exogenous randomness independent of the policy."""

import hashlib
import json
import subprocess
import sys

import numpy as np

from firefight.baselines.reference import ReferencePolicy
from sim_node import core as C
from sim_node.episode import run_episode, state_bytes
from sim_node.scenario import load_scenario
from simkit import scenario


class RandomCommands:
    """Uniform random (kind, target) per UAV: a policy unlike the reference in every way."""
    name = "random-commands"
    flight_mode = "planned"

    def __init__(self, seed):
        self.gen = np.random.default_rng(seed)

    def __call__(self, sim):
        kind = self.gen.integers(-1, 5, size=(sim.batch_size, sim.n_uav))
        target = self.gen.integers(0, max(sim.n_sources, 8), size=(sim.batch_size, sim.n_uav))
        return np.stack([kind, target], axis=-1)


def _sim_json(tmp_path, suite, seed, name):
    out = tmp_path / f"{name}.json"
    subprocess.run([sys.executable, "-m", "firefight.cli", "sim", "--suite", suite, "--seed",
                    str(seed), "--json", str(out)], check=True, capture_output=True)
    return json.loads(out.read_text())


def test_same_seed_same_hash_in_fresh_processes(tmp_path):
    a = _sim_json(tmp_path, "dynamic-medium", 3, "a")
    b = _sim_json(tmp_path, "dynamic-medium", 3, "b")
    c = _sim_json(tmp_path, "dynamic-medium", 4, "c")
    assert a["trajectory_sha256"] == b["trajectory_sha256"]
    assert a == b
    assert a["trajectory_sha256"] != c["trajectory_sha256"]


def test_batched_equals_single_bit_for_bit():
    sc = load_scenario("dynamic-high")
    seeds = [5, 6, 7, 8]
    policy = ReferencePolicy()
    batch = C.FireFightSim(sc, len(seeds))
    batch.reset(seeds)
    digests = [hashlib.sha256(state_bytes(batch, b)) for b in range(len(seeds))]
    while not batch.done.all() and batch.t.max() < 600:
        live = ~batch.done
        batch.step(policy(batch))
        for b in np.flatnonzero(live):
            digests[b].update(state_bytes(batch, b))
    for b, seed in enumerate(seeds):
        single = C.FireFightSim(sc, 1)
        single.reset([seed])
        d = hashlib.sha256(state_bytes(single, 0))
        while not single.done[0] and single.t[0] < batch.t[b]:
            single.step(policy(single))
            d.update(state_bytes(single, 0))
        assert d.hexdigest() == digests[b].hexdigest(), f"seed {seed} differs batched vs single"
        assert (single.raster[0] == batch.raster[b]).all()


def _trace(path):
    lines = [json.loads(line) for line in open(path)]
    return lines[0], {r["step"]: r for r in lines[1:]}


def test_two_policies_meet_the_same_instance(tmp_path):
    """Arrivals, failures and wind do not depend on the policy. With the text's slot cap an arrival
    appears only while a slot is unused, which does (tests/test_calibration.py); without the cap
    the whole exogenous world is the seed's alone."""
    sc = scenario(tmp_path, extends="dynamic-high", name="dynamic-high", hotspots={"slot_capacity": 0})
    run_episode(sc, 9, ReferencePolicy(), trace=tmp_path / "ref.jsonl")
    run_episode(sc, 9, RandomCommands(1), trace=tmp_path / "rnd.jsonl")
    lay_a, ref = _trace(tmp_path / "ref.jsonl")
    lay_b, rnd = _trace(tmp_path / "rnd.jsonl")
    assert lay_a == lay_b
    common = sorted(set(ref) & set(rnd))
    assert len(common) > 300
    diverged = [t for t in common if ref[t]["uav_x"] != rnd[t]["uav_x"]]
    assert diverged and diverged[0] <= 2  # the trajectories differ from the start...
    for key in ("arrivals", "failures", "wind_mps", "wind_dir_deg"):  # ...the world does not
        assert [ref[t][key] for t in common] == [rnd[t][key] for t in common], key
    assert sum(len(ref[t]["arrivals"]) for t in common) >= 5
    assert sum(len(ref[t]["failures"]) for t in common) >= 1


def test_reset_reproduces_the_layout_and_differs_across_seeds():
    sc = load_scenario("static")
    sim = C.FireFightSim(sc, 3)
    sim.reset([1, 1, 2])
    assert np.array_equal(sim.hf[0], sim.hf[1]) and np.array_equal(sim.sites[0], sim.sites[1])
    assert not np.array_equal(sim.hf[0], sim.hf[2])
