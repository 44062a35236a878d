"""Method registry: a method spec -> something that runs one seeded episode.

`firefight sim --method NAME[=VALUE]`, `firefight eval --methods M1,M2,...` and the benchmarks
look methods up here, so a new method is one entry in `METHODS`. A spec is `NAME` or `NAME=VALUE`;
each entry says whether its method takes a value (e.g. a learned policy, `hmappo=DIR`, will take
the folder of its exported model) and how help and errors name it. A value given to a method that
takes none, or missing for one that needs one, is an error (`BadMethodValue`), never silently
dropped.

Each factory takes the scenario (and the value, for a method that takes one) and returns an object
with `name`, `flight_mode` and `run(seed, trace=None, record=False, injections=()) -> EpisodeResult`
(`injections`: sim_node/injections.py, applied in that episode).

This module lives in `evaluation/`, not in the command-line package `firefight/`, so that no
package imports the command line.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


class SimPolicyMethod:
    """A sim-level policy (commands straight to the simulator), e.g. `reference`."""

    def __init__(self, scenario, policy):
        self.scenario, self.policy = scenario, policy
        self.name, self.flight_mode = policy.name, policy.flight_mode

    def run(self, seed, trace=None, record=False, injections=()):
        from sim_node.episode import run_episode
        return run_episode(self.scenario, seed, self.policy, trace=trace, record=record, injections=injections)


class HierarchyRun:
    """The three-level hierarchy (CCA -> BA -> UA) with one policy per level."""

    def __init__(self, scenario, make_method):
        from firefight.runtime.env import HierarchicalEnv
        self.env = HierarchicalEnv(scenario)
        self.method = make_method(self.env.caps)
        self.name, self.flight_mode = self.method.name, self.method.flight_mode

    def run(self, seed, trace=None, record=False, injections=()):
        from firefight.runtime.runner import run_hierarchy
        self.env.host.injections = list(injections)  # applied from the next reset on
        return run_hierarchy(self.env, self.method, seed, trace=trace, record=record)


def _reference(scenario):
    from firefight.baselines.reference import ReferencePolicy
    return SimPolicyMethod(scenario, ReferencePolicy())


def _greedy(scenario):
    from firefight.baselines.greedy import GreedyPolicy
    return SimPolicyMethod(scenario, GreedyPolicy())


def _astar_greedy(scenario):
    from firefight.baselines.astar_greedy import AStarGreedyPolicy
    return SimPolicyMethod(scenario, AStarGreedyPolicy())


def _ga(scenario, config="ga"):
    from firefight.baselines.ga import GAPolicy, load_ga_config
    return SimPolicyMethod(scenario, GAPolicy(load_ga_config(config)))


def _ga_reduced(scenario):
    return _ga(scenario, "ga_reduced")


def _optimizer_vrp(scenario, **override):
    from firefight.baselines.optimizer import RoutingPolicy, load_optimizer_config
    return SimPolicyMethod(scenario, RoutingPolicy(load_optimizer_config("optimizer_vrp", **override)))


def _optimizer_lsa(scenario):
    from firefight.baselines.optimizer import AssignmentPolicy, load_optimizer_config
    return SimPolicyMethod(scenario, AssignmentPolicy(load_optimizer_config("optimizer_lsa")))


def _scripted(scenario):
    from firefight.runtime.runner import scripted
    return HierarchyRun(scenario, scripted)


def _random(scenario):
    from firefight.runtime.runner import random_masked
    return HierarchyRun(scenario, random_masked)


def _torchscript(scenario, folder, greedy):
    from firefight.levels.config import load_levels
    from firefight.runtime.runner import torchscript
    from firefight.policies import PolicyFolderError
    try:
        return HierarchyRun(scenario, lambda caps: torchscript(folder, load_levels(), scenario, greedy))
    except PolicyFolderError as e:
        raise BadMethodValue(f"{'hmappo' if greedy else 'hmappo_sample'}={folder}: {e}") from None


def _flat_mappo(scenario, folder):
    from firefight.levels.config import load_levels
    from firefight.runtime.flat_env import FlatTorchScriptPolicy
    from firefight.policies import PolicyFolderError
    try:
        return SimPolicyMethod(scenario, FlatTorchScriptPolicy(folder, load_levels(), scenario))
    except PolicyFolderError as e:
        raise BadMethodValue(f"flat_mappo={folder}: {e}") from None


def _hmappo(scenario, folder):
    return _torchscript(scenario, folder, True)


def _hmappo_sample(scenario, folder):
    return _torchscript(scenario, folder, False)


@dataclass(frozen=True)
class Method:
    """One registry entry.

    `factory(scenario)` builds the method, or `factory(scenario, value)` when `value` names the
    value the method requires (shown as `NAME=<value>` in help and errors, e.g. "DIR"); `value=None`
    means the method takes no value.
    """

    factory: Callable
    value: str | None = None
    help: str = ""

    @property
    def takes_value(self) -> bool:
        return self.value is not None


METHODS: dict[str, Method] = {
    "reference": Method(_reference, help="a sim-level rule (not from the paper), planned flight"),
    "greedy": Method(_greedy, help="the paper's Greedy baseline (§5.3), direct flight"),
    "astar_greedy": Method(_astar_greedy, help="the paper's A*+Greedy baseline (§5.3), planned flight"),
    "ga": Method(_ga, help="the paper's GA baseline (§5.3), rerun every minute, direct flight"),
    "ga_reduced": Method(_ga_reduced, help="the GA with the reduced generation budget of CI (firefight/baselines/planners.yaml)"),
    # chosen on calibration seeds (docs/assumptions.md, 'The optimiser'): the routing plan
    "optimizer": Method(_optimizer_vrp, help="what a practitioner would deploy: the routing plan of optimizer_vrp"),
    "optimizer_vrp": Method(_optimizer_vrp, help="OR-Tools rolling-horizon routing with reloads, every minute, planned flight"),
    "optimizer_lsa": Method(_optimizer_lsa, help="min-cost assignment (linear_sum_assignment) every minute, planned flight"),
    "scripted": Method(_scripted, help="the three-level hierarchy with scripted policies"),
    "random": Method(_random, help="the three-level hierarchy with masked random policies"),
    "hmappo": Method(_hmappo, value="DIR", help="the hierarchy with the exported TorchScript policies of a policy "
                                                "folder (firefight/policies.py), argmax, each agent at batch 1 "
                                                "on one torch thread, as the nodes run them"),
    "hmappo_sample": Method(_hmappo_sample, value="DIR", help="as hmappo=DIR, each agent sampling its masked heads "
                                                              "with its own seeded generator"),
    "flat_mappo": Method(_flat_mappo, value="DIR", help="Flat MAPPO (ablation A2): the UAVs alone with the exported "
                                                        "TorchScript policies of a flat policy folder, argmax, each "
                                                        "at batch 1 on one torch thread"),
}


class MethodError(ValueError):
    """A method spec that names no method, or gives it a wrong value; the message says which."""


class UnknownMethod(MethodError):
    pass


class BadMethodValue(MethodError):
    pass


def known_methods() -> str:
    """The registry's specs as help and error messages show them: `greedy, ..., hmappo=DIR`."""
    return ", ".join(f"{n}={e.value}" if e.takes_value else n for n, e in METHODS.items())


def parse_method(spec: str) -> tuple[str, str | None]:
    """`NAME` or `NAME=VALUE` -> (name, value or None), checked against the registry (no scenario
    needed, so a command can check every spec before it runs anything)."""
    name, eq, value = spec.strip().partition("=")
    name = name.strip()
    if name not in METHODS:
        raise UnknownMethod(f"unknown method {name!r}; known: {known_methods()}")
    entry = METHODS[name]
    if not entry.takes_value:
        if eq:
            raise BadMethodValue(f"method {name!r} takes no argument, got {spec.strip()!r}; "
                                 f"write just {name!r}")
        return name, None
    if not value.strip():
        raise BadMethodValue(f"method {name!r} needs an argument: {name}={entry.value}")
    return name, value.strip()


def make_method(spec: str, scenario):
    """Build the method a spec names for `scenario`; raises `MethodError` on a bad spec."""
    name, value = parse_method(spec)
    entry = METHODS[name]
    return entry.factory(scenario, value) if entry.takes_value else entry.factory(scenario)
