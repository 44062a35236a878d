"""The messages the levels exchange (paper §3.3.1; docs/interfaces.md), one typed struct each, as JSON.

Every message starts with the same envelope: `schema` (its name), `version`, `sender`, `boot_id`
(increases across restarts of the sender), `seq` (per sender) and `step` (the simulation step it
belongs to). Every decision step sends each subordinate the *complete* command in force ("no
change" repeats it), so the last message alone restores a restarted receiver.

`encode(msg) -> bytes` and `decode(data, Type) -> msg`; decode validates types, ranges and the schema
name and raises `MessageError` naming the field. NaN and Infinity are not JSON and are refused.
On ROS these travel as `std_msgs/String` (the JSON text); in-process the same objects are passed.
"""

from __future__ import annotations

from typing import Annotated, ClassVar

import msgspec

VERSION = 5  # 2: BaTask carries the drop count at tasking; a BaSummary at every BA decision
#             3: UavStatus echoes the task in force with its drop count at tasking (a restarted base
#                takes its UAVs' tasks back from their latest status: docs/interfaces.md, 'Restarts')
#             4: UAV status `waiting_takeoff` (staggered departures; the codes after it move up by
#                one) and WorldState.uav_holding_slot (holding slots), both of the separation rules
#             5: WorldState.links_cut, the emulated network's state for the receivers' transport
#                filter (firefight/runtime/links.py); no agent reads it

# UAV status codes, in mission order; failed states last (the scripted CCA counts codes below
# `failed_returning` as working). The simulator (sim_node/core.py) and the observations
# (status / UAV_STATUS_MAX) read this one table.
UAV_STATUS_NAMES = ("standby", "waiting_takeoff", "to_water", "scooping", "to_hotspot", "at_hotspot",
                    "returning", "holding", "failed_returning", "repairing")
UAV_STATUS_MAX = len(UAV_STATUS_NAMES) - 1

NonNegInt = Annotated[int, msgspec.Meta(ge=0)]
Index = Annotated[int, msgspec.Meta(ge=-1)]  # -1 = none
Step = Annotated[int, msgspec.Meta(ge=0)]


class MessageError(ValueError):
    """A message could not be decoded; the text names the field (`$.uav_x[3]`)."""


class Envelope(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    SCHEMA: ClassVar[str] = ""
    schema: str
    version: int = VERSION
    sender: str
    boot_id: NonNegInt
    seq: NonNegInt
    step: Step


class EpisodeLayout(Envelope, kw_only=True):
    """Sent once per episode by the simulator; a new `episode_id` resets every recurrent state.
    Holds what is fixed for the episode and public: bases, sources, the no-fly polygons, the UAVs'
    home bases and the hotspot capacity (hotspots themselves arrive in world states)."""
    SCHEMA: ClassVar[str] = "firefight/episode_layout"
    episode_id: str
    suite: str
    seed: int
    flight_mode: str
    map_side_km: float
    bases: list[tuple[float, float]]
    sources: list[tuple[float, float]]
    source_quality: list[Annotated[float, msgspec.Meta(ge=0, le=1)]]
    uav_home: list[NonNegInt]
    hotspot_capacity: NonNegInt
    nofly_polygons: list[list[tuple[float, float]]]


class WorldState(Envelope, kw_only=True):
    """The global situation every 10 s of sim time, struct-of-arrays (paper §4.4). UAV lists are
    indexed by UAV id; hotspot lists hold only the hotspots present, with their ids."""
    SCHEMA: ClassVar[str] = "firefight/world_state"
    episode_id: str
    wind_mps: float
    wind_dir_deg: float
    uav_x: list[float]
    uav_y: list[float]
    uav_fuel: list[float]
    uav_water: list[float]
    uav_task: list[Annotated[int, msgspec.Meta(ge=-1, le=4)]]
    uav_target: list[Index]
    uav_done: list[bool]
    uav_failed: list[bool]
    uav_at_base: list[bool]
    uav_at_source: list[Index]
    uav_at_hotspot: list[Index]
    uav_status: list[Annotated[int, msgspec.Meta(ge=0, le=UAV_STATUS_MAX)]]
    uav_holding_slot: list[Index]  # holding slot at the site of its macro-action (docs/simulator.md), -1 none
    uav_drops: list[NonNegInt]
    hotspot_id: list[NonNegInt]
    hotspot_x: list[float]
    hotspot_y: list[float]
    hotspot_intensity: list[Annotated[float, msgspec.Meta(ge=0)]]
    hotspot_priority: list[Annotated[int, msgspec.Meta(ge=1, le=10)]]
    hotspot_appear_step: list[Step]
    events: list[str]
    done: bool
    # the links cut at this step, "a|b" sorted (e.g. "ba_1|cca"): read by the nodes' transport
    # filter, which drops what a cut link carries (firefight/runtime/links.py); the agents never see it
    links_cut: list[Annotated[str, msgspec.Meta(pattern=r"^[a-z0-9_]+\|[a-z0-9_]+$")]] = []


class CcaAssignment(Envelope, kw_only=True):
    """Command centre -> every base: the base in charge of each active hotspot (the whole map)."""
    SCHEMA: ClassVar[str] = "firefight/cca_assignment"
    episode_id: str
    hotspot_id: list[NonNegInt]
    base: list[NonNegInt]


class BaTask(Envelope, kw_only=True):
    """Base -> one of its UAVs at every BA decision: the hotspot it is to suppress (-1: none),
    complete each time, with the UAV's drop count when the task was given (the task ends with the
    next drop), so the last message alone restores the task on either side of the link."""
    SCHEMA: ClassVar[str] = "firefight/ba_task"
    episode_id: str
    base: NonNegInt
    uav: NonNegInt
    hotspot: Index
    drops_at_tasking: NonNegInt


class UavCommand(Envelope, kw_only=True):
    """UAV -> simulator: the macro-action for this step (kind -1 = continue)."""
    SCHEMA: ClassVar[str] = "firefight/uav_command"
    episode_id: str
    uav: NonNegInt
    kind: Annotated[int, msgspec.Meta(ge=-1, le=4)]
    target: Index


class UavStatus(Envelope, kw_only=True):
    """UAV -> its base, every step: what it is doing and what it has left, and the task it holds
    (`hotspot`, -1 none) with the drop count its base gave it with (`drops_at_tasking`), so the
    latest status alone gives a restarted base its UAV's task back."""
    SCHEMA: ClassVar[str] = "firefight/uav_status"
    episode_id: str
    uav: NonNegInt
    base: NonNegInt
    status: Annotated[int, msgspec.Meta(ge=0, le=UAV_STATUS_MAX)]
    fuel_kg: Annotated[float, msgspec.Meta(ge=0)]
    water_kg: Annotated[float, msgspec.Meta(ge=0)]
    hotspot: Index
    drops_at_tasking: NonNegInt


class BaSummary(Envelope, kw_only=True):
    """Base -> command centre at every BA decision, so the CCA always knows which summaries are
    due: the base's resource state, and the hotspots it cannot serve for want of an available UAV
    (paper §3.3.1: the BA reports so the CCA can reassign; empty when it can serve them all)."""
    SCHEMA: ClassVar[str] = "firefight/ba_summary"
    episode_id: str
    base: NonNegInt
    uavs: NonNegInt
    available: NonNegInt
    failed: NonNegInt
    mean_fuel_ratio: Annotated[float, msgspec.Meta(ge=0, le=1)]
    unserved_hotspots: list[NonNegInt]


class Event(Envelope, kw_only=True):
    """Simulator -> command centre and bases: E_t = 1 at this step, with its causes."""
    SCHEMA: ClassVar[str] = "firefight/event"
    episode_id: str
    causes: list[str]


MESSAGE_TYPES = (EpisodeLayout, WorldState, CcaAssignment, BaTask, UavCommand, UavStatus, BaSummary, Event)

_encoder = msgspec.json.Encoder()
_decoders = {t: msgspec.json.Decoder(t) for t in MESSAGE_TYPES}


def encode(msg: Envelope) -> bytes:
    return _encoder.encode(msg)


def decode(data: bytes | str, kind: type[Envelope]):
    """Decode and validate one message of type `kind`; raises MessageError naming the field."""
    try:
        msg = _decoders[kind].decode(data)
    except msgspec.ValidationError as e:
        raise MessageError(f"{kind.SCHEMA}: {e}") from None
    except msgspec.DecodeError as e:
        raise MessageError(f"{kind.SCHEMA}: not valid JSON ({e})") from None
    if msg.schema != kind.SCHEMA:
        raise MessageError(f"{kind.SCHEMA}: field `$.schema` is {msg.schema!r}, expected {kind.SCHEMA!r}")
    if msg.version != VERSION:
        raise MessageError(f"{kind.SCHEMA}: field `$.version` is {msg.version}, this build reads {VERSION}")
    _check_lengths(msg)
    return msg


def _check_lengths(msg) -> None:
    """Parallel lists must have equal lengths (msgspec cannot say so in the type)."""
    groups = {
        WorldState: (("uav_x", "uav_y", "uav_fuel", "uav_water", "uav_task", "uav_target", "uav_done",
                      "uav_failed", "uav_at_base", "uav_at_source", "uav_at_hotspot", "uav_status",
                      "uav_holding_slot", "uav_drops"),
                     ("hotspot_id", "hotspot_x", "hotspot_y", "hotspot_intensity", "hotspot_priority",
                      "hotspot_appear_step")),
        CcaAssignment: (("hotspot_id", "base"),),
        EpisodeLayout: (("sources", "source_quality"),),
    }.get(type(msg), ())
    for fields in groups:
        n = len(getattr(msg, fields[0]))
        for f in fields[1:]:
            if len(getattr(msg, f)) != n:
                raise MessageError(f"{msg.SCHEMA}: field `$.{f}` has {len(getattr(msg, f))} entries, "
                                   f"`$.{fields[0]}` has {n}")


class Outbox:
    """Stamps envelopes for one sender: schema, version, boot_id (its start time) and seq."""

    def __init__(self, sender: str, boot_id: int):
        self.sender = sender
        self.boot_id = boot_id
        self.seq = 0

    def make(self, message_type: type[Envelope], step: int, **fields):
        self.seq += 1
        return message_type(schema=message_type.SCHEMA, sender=self.sender, boot_id=self.boot_id, seq=self.seq,
                    step=step, **fields)
