"""Small builders for hand-made scenarios and layouts used across the tests."""

from __future__ import annotations

import numpy as np
import yaml

from sim_node import core as C
from sim_node.layout import Layout, build_airspace
from sim_node.scenario import load_scenario


def scenario(tmp_path, extends="static", **sections):
    """A user scenario file that extends a suite and overrides the given sections."""
    data = {"extends": extends, "name": "test"}
    data.update(sections)
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    return load_scenario(path=path)


def tiny(tmp_path, n_uav=1, n_src=1, n_hot=1, spread=False, **sections):
    """One base, no obstacles, spread off unless asked: numbers that can be worked by hand."""
    over = {
        "uav": {"per_base": [n_uav], **sections.pop("uav", {})},
        "water": {"count": n_src, **sections.pop("water", {})},
        "hotspots": {"initial": n_hot, **sections.pop("hotspots", {})},
        "fire": {"spread": spread, **sections.pop("fire", {})},
        "nofly": {"zones": 0, "ravines": 0},
    }
    over.update(sections)
    return scenario(tmp_path, **over)


def layout(sc, bases, sources, hotspots, intensity, quality=None, appear=None, polygons=(),
           priority=None):
    hotspots = np.asarray(hotspots, float)
    n = len(hotspots)
    return Layout(
        bases=np.asarray(bases, float),
        sources=np.asarray(sources, float),
        quality=np.ones(len(sources)) if quality is None else np.asarray(quality, float),
        hotspots=hotspots,
        intensity=np.asarray(intensity, float),
        priority=np.full(n, 5, np.int64) if priority is None else np.asarray(priority, np.int64),
        appear_step=np.zeros(n, np.int64) if appear is None else np.asarray(appear, np.int64),
        fire_core=hotspots.mean(axis=0),
        polygons=[np.asarray(p, float) for p in polygons],
        airspace=build_airspace([np.asarray(p, float) for p in polygons],
                                sc.nofly.zones + sc.nofly.ravines, sc.map.cell_m / 1000),
    )


def sim_on(sc, lay, seed=0, flight_mode="planned"):
    sim = C.FireFightSim(sc, 1, flight_mode)
    sim.load_layout(0, seed, lay)
    return sim


def command(sim, *per_uav):
    """Commands for env 0: each argument is (kind, target), a kind, or None for CONTINUE."""
    cmd = sim.idle_commands()
    for i, c in enumerate(per_uav):
        if c is None:
            continue
        kind, target = (c, 0) if isinstance(c, int) else c
        cmd[0, i] = (kind, target)
    return cmd


def step(sim, *per_uav):
    sim.step(command(sim, *per_uav))
    return sim.so[0, :, C.SO_REFUSED].copy()


STEP_KM = 500 * 10 / 3600  # benchmark cruise speed x dt


def hierarchy_step(env):
    """One step of the hierarchy, yielding (level, turns) before each level acts; each agent
    chooses with the policy `env.use` gave it."""
    from firefight.runtime.env import LEVELS
    for level in LEVELS:
        turns = env.observe(level)
        yield level, turns
        agents = env.agents[level]
        env.act(level, {t.agent: agents[t.agent].choose(t) for t in turns})


def run_steps(env, method, seed, steps):
    """Reset env with method's policies and drive it for `steps` steps, yielding (level, turns)."""
    env.use(method.policies, method.greedy)
    env.reset(seed)
    while not env.done and env.t < steps:
        yield from hierarchy_step(env)
