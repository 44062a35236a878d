"""Scenario files: load, merge and validate.

A scenario is the base file (`scenarios/base.yaml`, every constant once with its source) overlaid
by a suite file that holds only what the suite changes. A user file names what it builds on with
`extends:` (a suite name or a path) and is validated the same way. Validation is msgspec's typed
conversion: an unknown key, a wrong type or an out-of-range value raises `ScenarioError` naming the
file, the key and the allowed range.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

import msgspec
import numpy as np
import yaml

SUITES = (
    "static",
    "dynamic-low",
    "dynamic-medium",
    "dynamic-high",
    "scale-small",
    "scale-medium",
    "scale-large",
)

NonNeg = Annotated[float, msgspec.Meta(ge=0)]
Pos = Annotated[float, msgspec.Meta(gt=0)]
Unit = Annotated[float, msgspec.Meta(ge=0, le=1)]
PosInt = Annotated[int, msgspec.Meta(ge=1)]
NonNegInt = Annotated[int, msgspec.Meta(ge=0)]
Range = Annotated[tuple[NonNeg, NonNeg], msgspec.Meta()]


class _Section(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    pass


class Time(_Section):
    dt_s: Pos
    step_limit_min: Pos


class Map(_Section):
    side_km: Annotated[float, msgspec.Meta(ge=10, le=1000)]
    cell_m: Annotated[float, msgspec.Meta(ge=10, le=1000)]
    reference_side_km: Pos


class Uav(_Section):
    per_base: Annotated[list[PosInt], msgspec.Meta(min_length=1, max_length=8)]
    water_capacity_kg: Pos
    fuel_capacity_kg: Pos
    fuel_per_km_kg: Pos
    fuel_reserve_kg: NonNeg
    cruise_speed_kmh: Pos
    scoop_rate_kg_s: Pos
    failure_prob_per_10min: Unit
    repair_min: NonNeg


class Bases(_Section):
    min_pairwise_km: NonNeg
    nearest_to_fire_min_km: NonNeg
    farthest_to_fire_min_km: NonNeg


class Water(_Section):
    count: Annotated[int, msgspec.Meta(ge=1, le=8)]
    quality: tuple[Unit, Unit]
    quality_threshold: Unit
    base_distance_km: Range
    # which base-source distances lie in base_distance_km (docs/assumptions.md, 'Calibration readings')
    base_distance_rule: Literal["every_pair", "base_nearest", "source_nearest"]
    fire_distance_km: Range  # the farthest source from the fire core lies in this range


class Hotspots(_Section):
    initial: Annotated[int, msgspec.Meta(ge=1, le=200)]
    intensity_initial: Range
    intensity_arrival: Range
    priority: tuple[Annotated[int, msgspec.Meta(ge=1, le=10)], Annotated[int, msgspec.Meta(ge=1, le=10)]]
    safe_intensity: NonNeg
    fire_front_km: Range
    fire_core_region_km: tuple[Range, Range]
    arrival_radius_km: NonNeg
    arrival_interval_min: NonNeg
    slot_capacity: NonNegInt  # an arrival appears only while fewer hotspots are active; 0: no cap
    max_uavs_per_hotspot: PosInt
    uavs_per_hotspot_rule: Literal["fixed", "by_intensity"]
    injected_capacity: NonNegInt  # hotspot identities kept free for fires injected by hand (sim_node/injections.py)


class Fire(_Section):
    spread: bool
    p_base: Unit
    p_wind_per_mps: NonNeg
    p_slope: NonNeg
    p_max: Unit
    growth: Annotated[float, msgspec.Meta(ge=1)]
    burn_km2: NonNeg
    slope_deg: Annotated[float, msgspec.Meta(ge=0, le=90)]
    drop_effectiveness: Annotated[float, msgspec.Meta(gt=0, le=10)]


class Wind(_Section):
    mean_mps: NonNeg
    fluctuation_mps: NonNeg
    change_min: Pos
    direction_deg: Annotated[float, msgspec.Meta(ge=0, lt=360)]
    direction_jitter_deg: Annotated[float, msgspec.Meta(ge=0, le=180)]


class Events(_Section):
    new_hotspot_intensity: NonNeg
    low_fuel_ratio: Unit
    spread_growth_ratio: NonNeg
    spread_growth_window_min: Pos


class NoFly(_Section):
    zones: Annotated[int, msgspec.Meta(ge=0, le=16)]
    zone_radius_km: Range
    ravines: Annotated[int, msgspec.Meta(ge=0, le=16)]
    ravine_length_km: Range
    ravine_width_km: Range
    near_fire_km: Range
    site_clearance_km: NonNeg


class Safety(_Section):
    separation_km: NonNeg
    takeoffs_per_base_per_step: NonNegInt  # 0 = no limit
    slot_spacing_km: NonNeg                # 0 = no holding slots: every UAV uses the site point


class Objective(_Section):
    w_time: NonNeg
    w_fire: NonNeg
    w_cost: NonNeg


class Scenario(_Section):
    time: Time
    map: Map
    uav: Uav
    bases: Bases
    water: Water
    hotspots: Hotspots
    fire: Fire
    wind: Wind
    events: Events
    nofly: NoFly
    safety: Safety
    objective: Objective
    name: str = "custom"

    # Derived quantities used everywhere; computed here once so no caller re-derives them.
    @property
    def n_bases(self) -> int:
        return len(self.uav.per_base)

    @property
    def n_uavs(self) -> int:
        return sum(self.uav.per_base)

    @property
    def uav_homes(self) -> np.ndarray:
        """Each UAV's home base, in UAV order: the first `per_base[0]` UAVs belong to base 0, ..."""
        return np.repeat(np.arange(self.n_bases), self.uav.per_base)

    @property
    def step_limit(self) -> int:
        return int(round(self.time.step_limit_min * 60 / self.time.dt_s))

    @property
    def n_arrivals(self) -> int:
        """New hotspots scheduled strictly before the step limit."""
        if self.hotspots.arrival_interval_min <= 0:
            return 0
        every = self.arrival_every_steps
        return (self.step_limit - 1) // every

    @property
    def arrival_every_steps(self) -> int:
        return max(1, int(round(self.hotspots.arrival_interval_min * 60 / self.time.dt_s)))

    @property
    def n_hotspots_scheduled(self) -> int:
        """The hotspots of the layout: the initial ones plus all scheduled arrivals."""
        return self.hotspots.initial + self.n_arrivals

    @property
    def n_hotspots_total(self) -> int:
        """Every hotspot the episode can ever hold: the layout's, then those kept for injected fires."""
        return self.n_hotspots_scheduled + self.hotspots.injected_capacity

    @property
    def scale(self) -> float:
        return self.map.side_km / self.map.reference_side_km


class ScenarioError(ValueError):
    """A scenario file is malformed; the message names the file, the key and what is allowed."""


_RANGE_KEYS = {  # (low, high) pairs that must be ordered
    ("water", "quality"), ("water", "base_distance_km"), ("water", "fire_distance_km"), ("hotspots", "intensity_initial"),
    ("hotspots", "intensity_arrival"), ("hotspots", "priority"), ("hotspots", "fire_front_km"),
    ("nofly", "zone_radius_km"), ("nofly", "ravine_length_km"), ("nofly", "ravine_width_km"),
    ("nofly", "near_fire_km"),
}


def _read_yaml(path: Path) -> dict:
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise ScenarioError(f"{path}: not valid YAML: {e}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: top level must be a mapping of sections, got {type(data).__name__}")
    return data


def _suite_path(name: str) -> Path:
    return Path(str(resources.files("sim_node") / "scenarios" / f"{name}.yaml"))


def _merge(base: dict, over: dict, origin: dict, path: str, where: Path) -> None:
    """Overlay `over` onto `base` in place, remembering which file set each key."""
    for key, value in over.items():
        key_path = f"{path}.{key}" if path else str(key)
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            _merge(base[key], value, origin, key_path, where)
        else:
            base[key] = value
        origin[key_path] = where


def _layers(path: Path, seen: tuple[Path, ...] = ()) -> list[tuple[Path, dict]]:
    if path in seen:
        raise ScenarioError(f"{path}: `extends` forms a cycle: {' -> '.join(map(str, seen + (path,)))}")
    data = _read_yaml(path)
    parent = data.pop("extends", None)
    if parent is None:
        return [(path, data)]
    if not isinstance(parent, str):
        raise ScenarioError(f"{path}: key `extends` must be a suite name or a path, got {parent!r}")
    parent_path = _suite_path(parent) if parent in SUITES else (path.parent / parent)
    return _layers(parent_path, seen + (path,)) + [(path, data)]


def load_scenario(suite: str | None = None, path: str | Path | None = None) -> Scenario:
    """Load a suite by name, or a user file (which may `extends:` a suite), over the base file."""
    if (suite is None) == (path is None):
        raise ValueError("give exactly one of suite or path")
    if suite is not None and suite not in SUITES:
        raise ScenarioError(f"unknown suite {suite!r}; known: {', '.join(SUITES)}")
    top = _suite_path(suite) if suite is not None else Path(path)
    base_path = _suite_path("base")
    merged: dict = {}
    origin: dict = {}
    for where, data in [(base_path, _read_yaml(base_path))] + _layers(top):
        _merge(merged, data, origin, "", where)
    try:
        scenario = msgspec.convert(merged, Scenario)
    except msgspec.ValidationError as e:
        raise ScenarioError(_explain(str(e), origin, top)) from None
    for section, key in _RANGE_KEYS:
        lo, hi = getattr(getattr(scenario, section), key)
        if lo > hi:
            where = origin.get(f"{section}.{key}", top)
            raise ScenarioError(f"{where}: key `{section}.{key}` must be [low, high] with low <= high, got [{lo}, {hi}]")
    if scenario.fire.p_base > scenario.fire.p_max:
        raise ScenarioError(f"{origin.get('fire.p_base', top)}: key `fire.p_base` must be <= fire.p_max ({scenario.fire.p_max})")
    return scenario


def _explain(message: str, origin: dict, top: Path) -> str:
    """Turn msgspec's `... - at `$.uav.speed`` into `file: key `uav.speed`: ...`."""
    text, _, at = message.partition(" - at `$")
    key = at.rstrip("`").lstrip(".")
    key = key.replace("[", ".").replace("]", "")
    unknown = text.startswith("Object contains unknown field")
    if unknown:
        field = text.split("`")[1]
        key = f"{key}.{field}" if key else field
    where = None
    probe = key
    while probe and where is None:
        where = origin.get(probe)
        probe = probe.rpartition(".")[0]
    where = where or top
    if unknown:
        return f"{where}: unknown key `{key}`"
    return f"{where}: key `{key}`: {text}"
