"""The levels' configuration (`levels.yaml`): capacities, intervals, normalisation, rewards.

Validated like the scenario files: an unknown key, a wrong type or an out-of-range value raises
`LevelsError` naming the file and the key."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import msgspec
import yaml

DEFAULT = Path(__file__).with_name("levels.yaml")
# docs/assumptions.md, 'Seeds': evaluation uses layout seeds 0..N-1 and validation 10000-10099, so
# training draws from [10^9, 2^63): no training episode ever meets either
TRAINING_SEED_BASE = 10**9


def training_seed(rng) -> int:
    """The next training layout seed from a numpy Generator."""
    return int(rng.integers(TRAINING_SEED_BASE, 2**63 - 1, dtype="int64"))
PosInt = Annotated[int, msgspec.Meta(ge=1)]
NonNeg = Annotated[float, msgspec.Meta(ge=0)]


class _S(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    pass


class Intervals(_S):
    cca_steps: PosInt
    ba_steps: PosInt
    ua_steps: Annotated[int, msgspec.Meta(ge=1, le=1)]
    summary_steps: PosInt


class Capacities(_S):
    hotspots: PosInt
    bases: PosInt
    uavs: PosInt
    sources: PosInt
    ba_hotspots: PosInt
    ba_uavs: PosInt
    ba_sources: PosInt
    ua_sources: PosInt
    ua_neighbours: PosInt
    ua_source_head: PosInt
    flat_hotspots: PosInt
    flat_sources: PosInt
    flat_hotspot_head: PosInt

    # observation and head sizes (paper §3.2; docs/spaces.md)
    @property
    def cca_obs(self) -> int:
        return 4 * self.hotspots + 3 * self.bases + self.uavs * (self.bases + 3) + 3 * self.sources + 1

    @property
    def cca_heads(self) -> int:
        return self.hotspots * self.bases

    @property
    def ba_obs(self) -> int:
        return 4 * self.ba_hotspots + 5 * self.ba_uavs + 3 * self.ba_sources + 3

    @property
    def ba_heads(self) -> int:
        return self.ba_uavs + self.ba_hotspots

    @property
    def ua_obs(self) -> int:
        return 3 + 8 + 4 * self.ua_sources + 3 * self.ua_neighbours

    @property
    def ua_heads(self) -> int:
        return 5 + self.ua_source_head

    @property
    def flat_obs(self) -> int:
        return self.ua_obs + 4 * self.flat_hotspots + 3 * self.flat_sources

    @property
    def flat_heads(self) -> int:
        return 5 + max(self.ua_source_head, self.flat_hotspot_head)

    @property
    def flat_actions(self) -> int:
        """Flat MAPPO's Discrete action (firefight/runtime/flat_env.py): a goto_water per source slot, scoop,
        a goto_hotspot per hotspot slot, drop, return."""
        return self.ua_source_head + 1 + self.flat_hotspot_head + 2

    @property
    def critic(self) -> int:
        """Global state (the CCA's view with full information) + the commands in force."""
        return self.cca_obs + self.cca_heads + self.bases * self.ba_heads + self.uavs * self.ua_heads


class CapacityOverride(_S):
    bases: PosInt | None = None
    uavs: PosInt | None = None
    hotspots: PosInt | None = None
    sources: PosInt | None = None
    ba_uavs: PosInt | None = None


class Normalisation(_S):
    intensity: Annotated[float, msgspec.Meta(gt=0)]


class CcaReward(_S):
    w_fire: NonNeg
    w_time: NonNeg
    w_balance: NonNeg
    fire_scale: Annotated[float, msgspec.Meta(gt=0)]
    time_unit_s: Annotated[float, msgspec.Meta(gt=0)]


class BaReward(_S):
    alpha: Annotated[float, msgspec.Meta(ge=0, le=1)]
    w_comp: NonNeg
    w_idle: NonNeg
    comp_scale: Annotated[float, msgspec.Meta(gt=0)]


class UaReward(_S):
    drop: float
    scoop: float
    fuel_per_kg: NonNeg
    time_per_s: NonNeg
    low_fuel: float
    nofly: float
    progress_per_km: float
    scale: Annotated[float, msgspec.Meta(gt=0)]


class Rewards(_S):
    cca: CcaReward
    ba: BaReward
    ua: UaReward


class Levels(_S):
    intervals: Intervals
    capacities: Capacities
    by_suite: dict[str, CapacityOverride]
    normalisation: Normalisation
    rewards: Rewards

    def capacities_for(self, suite: str) -> Capacities:
        over = self.by_suite.get(suite)
        if over is None:
            return self.capacities
        changes = {k: v for k in over.__struct_fields__ if (v := getattr(over, k)) is not None}
        return msgspec.structs.replace(self.capacities, **changes)


class LevelsError(ValueError):
    pass


def load_levels(path: str | Path = DEFAULT) -> Levels:
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
        return msgspec.convert(data, Levels)
    except OSError as e:
        raise LevelsError(f"{path}: cannot read: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise LevelsError(f"{path}: not valid YAML: {e}") from None
    except msgspec.ValidationError as e:
        text, _, at = str(e).partition(" - at `$")
        raise LevelsError(f"{path}: key `{at.rstrip('`').lstrip('.')}`: {text}") from None


def check_fits(caps: Capacities, scenario) -> None:
    """The scenario's bases, UAVs and sources must fit the capacities (hotspots may not: K-means)."""
    for name, have, cap in (("bases", scenario.n_bases, caps.bases), ("uavs", scenario.n_uavs, caps.uavs),
                            ("sources", scenario.water.count, caps.sources),
                            ("ba_uavs", max(scenario.uav.per_base), caps.ba_uavs)):
        if have > cap:
            raise LevelsError(f"scenario {scenario.name!r} has {have} {name}, capacity `{name}` is {cap}; "
                              f"add a `by_suite: {scenario.name}:` block to levels.yaml")
