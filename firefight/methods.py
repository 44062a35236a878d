"""Method registry: a name on the command line -> something that runs one seeded episode.

`firefight sim --method NAME` (and later `firefight eval`) look methods up here, so a new method is
one entry. Each factory takes the scenario and returns an object with `name`, `flight_mode` and
`run(seed, trace=None, record=False) -> EpisodeResult`.
"""

from __future__ import annotations


class SimPolicyMethod:
    """A sim-level policy (commands straight to the simulator), e.g. `reference`."""

    def __init__(self, scenario, policy):
        self.scenario, self.policy = scenario, policy
        self.name, self.flight_mode = policy.name, policy.flight_mode

    def run(self, seed, trace=None, record=False):
        from sim_node.episode import run_episode
        return run_episode(self.scenario, seed, self.policy, trace=trace, record=record)


class HierarchyRun:
    """The three-level hierarchy (CCA -> BA -> UA) with one policy per level."""

    def __init__(self, scenario, make_method):
        from hierarchy.env import HierarchicalEnv
        self.env = HierarchicalEnv(scenario)
        self.method = make_method(self.env.caps)
        self.name, self.flight_mode = self.method.name, self.method.flight_mode

    def run(self, seed, trace=None, record=False):
        from hierarchy.runner import run_hierarchy
        return run_hierarchy(self.env, self.method, seed, trace=trace, record=record)


def _reference(scenario):
    from baselines.reference import ReferencePolicy
    return SimPolicyMethod(scenario, ReferencePolicy())


def _greedy(scenario):
    from baselines.greedy import GreedyPolicy
    return SimPolicyMethod(scenario, GreedyPolicy())


def _astar_greedy(scenario):
    from baselines.astar_greedy import AStarGreedyPolicy
    return SimPolicyMethod(scenario, AStarGreedyPolicy())


def _scripted(scenario):
    from hierarchy.runner import scripted
    return HierarchyRun(scenario, scripted)


def _random(scenario):
    from hierarchy.runner import random_masked
    return HierarchyRun(scenario, random_masked)


METHODS = {"reference": _reference, "greedy": _greedy, "astar_greedy": _astar_greedy,
           "scripted": _scripted, "random": _random}


class UnknownMethod(ValueError):
    pass


def make_method(spec: str, scenario):
    name = spec.split("=", 1)[0]
    if name not in METHODS:
        raise UnknownMethod(f"unknown method {name!r}; known: {', '.join(METHODS)}")
    return METHODS[name](scenario)
