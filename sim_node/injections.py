"""Events a user injects into an episode: fires, UAV failures, link cuts and restores.

An injections file is a YAML list; each item has one key, its kind:

    - fire:    {x_km: 30.5, y_km: 62.0, intensity: 3600, priority: 8, at_step: 40}
    - failure: {uav: 3, repair_min: 10, at_step: 55}     # or repair_steps: 60; neither: the scenario's
    - link:    {action: cut, base: 1, peer: cca, at_step: 20}      # CCA - BA 1
    - link:    {action: cut, base: 0, peer: uav_2, at_step: 20}    # BA 0 - UAV 2 (one of base 0's)
    - link:    {action: restore, base: 1, peer: all, at_step: 80}  # CCA - BA 1 and BA 1 - each of its UAVs

`at_step` is the step whose world state first shows the event: a fire appears then as a scheduled
arrival does (above the scenario's event threshold it is a `new_hotspot` event, so the CCA decides
at that step and the BAs at that step and the next: docs/interfaces.md, 'Order within a step'); a
failure strikes then (a `uav_failure` event: the UAV flies home, is repaired, and its base gives its
hotspot to another UAV); a link is cut or restored from that step's messages on.

`load_injections(path, scenario)` and `parse_injections(items, scenario)` validate everything
against the scenario and raise InjectionError naming the item and field; `Schedule` applies them to
a simulator environment (fires and failures) and says which links change at a step (the bus,
firefight/runtime/env.py, cuts them). The simulator host (sim_node/host.py) runs a schedule, so
`firefight sim --inject FILE`, `firefight eval --inject FILE` and the simulator node's services
(sim_node/node.py) share this one model.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Annotated, Literal

import msgspec
import numpy as np
import yaml

from sim_node import core as C
from sim_node.scenario import Scenario

Step = Annotated[int, msgspec.Meta(ge=1)]
Km = Annotated[float, msgspec.Meta(ge=0)]


class InjectionError(ValueError):
    """An injection does not fit; the text names the item and field."""


class Fire(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    x_km: Km
    y_km: Km
    intensity: Annotated[float, msgspec.Meta(gt=0)]
    priority: Annotated[int, msgspec.Meta(ge=1, le=10)] = 5  # assumed: the middle of paper §2.1's 1..10
    at_step: Step | None = None  # None: the next step (a service request)


class Failure(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    uav: Annotated[int, msgspec.Meta(ge=0)]
    repair_min: Annotated[float, msgspec.Meta(gt=0)] | None = None
    repair_steps: Annotated[int, msgspec.Meta(ge=1)] | None = None
    at_step: Step | None = None


class Link(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    action: Literal["cut", "restore"]
    base: Annotated[int, msgspec.Meta(ge=0)]
    peer: str  # "cca", "uav_<i>" (one of the base's UAVs) or "all"
    at_step: Step | None = None


KINDS = {"fire": Fire, "failure": Failure, "link": Link}
_UAV_PEER = re.compile(r"uav_(\d+)$")


def check(item, scenario: Scenario, where: str = "injection"):
    """The scenario-dependent checks msgspec cannot make; raises InjectionError naming the field."""
    side = scenario.map.side_km
    if isinstance(item, Fire):
        for name in ("x_km", "y_km"):
            v = getattr(item, name)
            if not math.isfinite(v) or v > side:
                raise InjectionError(f"{where}: field `{name}` is {v}, the map is 0..{side:g} km")
        lo = scenario.hotspots.safe_intensity
        if not math.isfinite(item.intensity) or item.intensity <= lo:
            raise InjectionError(f"{where}: field `intensity` is {item.intensity}, a fire burns above "
                                 f"{lo:g} (hotspots.safe_intensity)")
    elif isinstance(item, Failure):
        if item.uav >= scenario.n_uavs:
            raise InjectionError(f"{where}: field `uav` is {item.uav}, there are {scenario.n_uavs} UAVs")
        if item.repair_min is not None and item.repair_steps is not None:
            raise InjectionError(f"{where}: give `repair_min` or `repair_steps`, not both")
        if item.repair_min is not None and not math.isfinite(item.repair_min):
            raise InjectionError(f"{where}: field `repair_min` is {item.repair_min}")
    elif isinstance(item, Link):
        if item.base >= scenario.n_bases:
            raise InjectionError(f"{where}: field `base` is {item.base}, there are {scenario.n_bases} bases")
        m = _UAV_PEER.match(item.peer)
        if item.peer not in ("cca", "all") and not m:
            raise InjectionError(f"{where}: field `peer` is {item.peer!r}, expected cca, uav_<i> or all")
        if m and not 0 <= int(m.group(1)) < scenario.n_uavs:
            raise InjectionError(f"{where}: field `peer` is {item.peer!r}, there are {scenario.n_uavs} UAVs")
        if m and uav_base(scenario, int(m.group(1))) != item.base:
            raise InjectionError(f"{where}: field `peer` is {item.peer!r}, which belongs to base "
                                 f"{uav_base(scenario, int(m.group(1)))}, not {item.base}")
    if item.at_step is not None and item.at_step >= scenario.step_limit:
        raise InjectionError(f"{where}: field `at_step` is {item.at_step}, the episode ends by step "
                             f"{scenario.step_limit}")
    return item


def uav_base(scenario: Scenario, i: int) -> int:
    return int(scenario.uav_homes[i])


def convert(kind: str, fields, scenario: Scenario, where: str = "injection"):
    """One injection of `kind` from a mapping (a file item's value, a service request), checked."""
    if kind not in KINDS:
        raise InjectionError(f"{where}: kind {kind!r}, expected one of {', '.join(KINDS)}")
    try:
        item = msgspec.convert(fields, KINDS[kind], strict=False)
    except msgspec.ValidationError as e:
        raise InjectionError(f"{where}.{kind}: {e}") from None
    return check(item, scenario, f"{where}.{kind}")


def parse_injections(items, scenario: Scenario, where: str = "injections") -> list:
    """A list of one-key mappings -> checked injections, each with its at_step (required here)."""
    if not isinstance(items, list):
        raise InjectionError(f"{where}: expected a list of injections, got {type(items).__name__}")
    out = []
    for n, entry in enumerate(items):
        here = f"{where}[{n}]"
        if not isinstance(entry, dict) or len(entry) != 1:
            raise InjectionError(f"{here}: expected one key (fire, failure or link) with its fields")
        (kind, fields), = entry.items()
        item = convert(str(kind), fields, scenario, here)
        if item.at_step is None:
            raise InjectionError(f"{here}.{kind}: field `at_step` is required in an injections file")
        out.append(item)
    return out


def load_injections(path: str | Path, scenario: Scenario) -> list:
    path = Path(path)
    try:
        items = yaml.safe_load(path.read_text())
    except OSError as e:
        raise InjectionError(f"{path}: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise InjectionError(f"{path}: not YAML: {e}") from None
    return parse_injections([] if items is None else items, scenario, str(path))


def as_item(item) -> dict:
    """The file form of one injection (what `load_injections` reads back)."""
    kind = next(k for k, v in KINDS.items() if isinstance(item, v))
    return {kind: {k: v for k, v in msgspec.structs.asdict(item).items() if v is not None}}


def link_name(a: str, b: str) -> str:
    """One link's name, the same from either end: its two agents sorted, "ba_1|cca"."""
    return "|".join(sorted((a, b)))


def link_pairs(scenario: Scenario, link: Link) -> list[tuple[str, str]]:
    """The agent pairs (bus names) a link injection cuts or restores."""
    ba = f"ba_{link.base}"
    if link.peer == "cca":
        return [("cca", ba)]
    if link.peer == "all":
        return [("cca", ba)] + [(ba, f"uav_{i}") for i in range(scenario.n_uavs)
                                if uav_base(scenario, i) == link.base]
    return [(ba, link.peer)]


def repair_steps(scenario: Scenario, failure: Failure) -> int:
    if failure.repair_steps is not None:
        return failure.repair_steps
    minutes = scenario.uav.repair_min if failure.repair_min is None else failure.repair_min
    return max(1, round(minutes * 60 / scenario.time.dt_s))


class Schedule:
    """The injections of one episode on one simulator environment.

    `begin(sim)` after reset schedules the fires (they appear through the kernel's arrivals);
    `add(item, sim)` takes one more during the episode (a service request; at_step None = the next
    step) and returns the item as scheduled; `after_step(sim)` strikes the failures due at the new
    step; `cut_links(t)` applies the link changes of step t and names the links cut from then on.
    `log` records what was applied."""

    def __init__(self, scenario: Scenario, items=()):
        self.scenario = scenario
        self.items = list(items)

    def begin(self, sim: C.FireFightSim, b: int = 0) -> None:
        self.pending_failures: list[Failure] = []
        self.links: list[Link] = []
        self.cut: set[str] = set()
        self.log: list[dict] = []
        for n, item in enumerate(self.items):
            self._take(item, sim, b, f"injections[{n}]")

    def add(self, item, sim: C.FireFightSim, b: int = 0):
        """One more injection now; InjectionError with the reason when it cannot be taken."""
        t = int(sim.ei[b, C.T])
        if sim.done[b]:
            raise InjectionError(f"the episode is over (step {t})")
        if item.at_step is None:
            item = msgspec.structs.replace(item, at_step=t + 1)
        elif item.at_step <= t:
            raise InjectionError(f"field `at_step` is {item.at_step}, step {t} has already been published")
        self._take(item, sim, b, "injection")
        self.items.append(item)
        return item

    def _take(self, item, sim, b, where) -> None:
        check(item, self.scenario, where)
        if isinstance(item, Fire):
            try:
                k = sim.schedule_hotspot(b, item.x_km, item.y_km, item.intensity, item.priority, item.at_step)
            except ValueError as e:
                raise InjectionError(f"{where}.fire: {e}") from None
            self.log.append({"step": item.at_step, "kind": "fire", "hotspot": k})
        elif isinstance(item, Failure):
            self.pending_failures.append(item)
        else:
            self.links.append(item)

    def after_step(self, sim: C.FireFightSim, b: int = 0) -> None:
        t = int(sim.ei[b, C.T])
        due = [f for f in self.pending_failures if f.at_step == t]
        self.pending_failures = [f for f in self.pending_failures if f.at_step > t]
        for f in due:
            sim.fail_now(b, f.uav, repair_steps(self.scenario, f))
            self.log.append({"step": t, "kind": "failure", "uav": f.uav})

    def cut_links(self, t: int) -> list[str]:
        """The links cut at step t (link_name, sorted) once that step's cuts and restores are
        applied; called once per step, in order, before the step's world state is published."""
        for link in self.links:
            if link.at_step == t:
                for a, b in link_pairs(self.scenario, link):
                    (self.cut.add if link.action == "cut" else self.cut.discard)(link_name(a, b))
        return sorted(self.cut)

    def summary(self) -> dict:
        """For the metrics: how many injections of each kind the episode had."""
        return {kind: sum(isinstance(i, cls) for i in self.items) for kind, cls in KINDS.items()}
