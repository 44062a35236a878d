"""Messages round-trip; corrupted ones raise MessageError naming the field."""

import json

import pytest

from firefight_msgs_json import (BaSummary, BaTask, CcaAssignment, EpisodeLayout, Event, MessageError,
                                 Outbox, UavCommand, UavStatus, VERSION, WorldState, decode,
                                 encode)
from sim_node import core as C
from sim_node.scenario import load_scenario
from sim_node.view import layout_message, world_message


@pytest.fixture(scope="module")
def world():
    sim = C.FireFightSim(load_scenario("dynamic-low"), 1)
    sim.reset([2])
    out = Outbox("sim", 99)
    return layout_message(sim, 0, out), world_message(sim, 0, out), out


def test_every_message_round_trips(world):
    layout, state, out = world
    o = Outbox("ba_1", 5)
    msgs = [layout, state,
            o.make(CcaAssignment, 6, episode_id="e", hotspot_id=[0, 3], base=[2, 1]),
            o.make(BaTask, 6, episode_id="e", base=1, uav=4, hotspot=3, drops_at_tasking=2),
            o.make(UavCommand, 7, episode_id="e", uav=4, kind=C.GOTO_WATER, target=1),
            o.make(UavStatus, 7, episode_id="e", uav=4, base=1, status=1, fuel_kg=2987.5, water_kg=0.0, hotspot=3,
                   drops_at_tasking=1),
            o.make(BaSummary, 12, episode_id="e", base=1, uavs=3, available=0, failed=1,
                   mean_fuel_ratio=0.7, unserved_hotspots=[3]),
            o.make(Event, 13, episode_id="e", causes=["uav_failure"])]
    for m in msgs:
        back = decode(encode(m), type(m))
        assert back == m
    assert [m.seq for m in msgs[2:]] == [1, 2, 3, 4, 5, 6]  # the outbox numbers its messages
    assert state.uav_fuel == [3000.0] * 10 and len(state.hotspot_id) == 8


def test_floats_survive_json_bit_for_bit(world):
    _, state, _ = world
    back = decode(encode(state), WorldState)
    assert back.hotspot_intensity == state.hotspot_intensity and back.uav_x == state.uav_x


@pytest.mark.parametrize("field, value, expected", [
    ("kind", 9, "Expected `int` <= 4 - at `$.kind`"),
    ("uav", "four", "Expected `int`, got `str` - at `$.uav`"),
    ("target", -3, "Expected `int` >= -1 - at `$.target`"),
    ("schema", "firefight/uav_status", "field `$.schema` is 'firefight/uav_status'"),
    ("version", 3, f"field `$.version` is 3, this build reads {VERSION}"),
    ("colour", "red", "Object contains unknown field `colour`"),
])
def test_corrupted_command_names_the_field(field, value, expected):
    good = json.loads(encode(Outbox("uav_4", 1).make(UavCommand, 3, episode_id="e", uav=4, kind=0, target=1)))
    good[field] = value
    with pytest.raises(MessageError) as err:
        decode(json.dumps(good), UavCommand)
    assert expected in str(err.value) and "firefight/uav_command" in str(err.value)


def test_nan_infinity_and_bad_json_are_refused(world):
    _, state, _ = world
    text = encode(state).decode()
    wind = f'"wind_mps":{json.dumps(state.wind_mps)}'
    assert wind in text
    for bad in (text.replace(wind, '"wind_mps":NaN'), text.replace(wind, '"wind_mps":Infinity'), text[:-5]):
        with pytest.raises(MessageError, match="not valid JSON"):
            decode(bad, WorldState)
    nan = Outbox("uav_1", 1).make(UavStatus, 1, episode_id="e", uav=1, base=0, status=0,
                                  fuel_kg=float("nan"), water_kg=0.0, hotspot=-1,
                                  drops_at_tasking=0)
    with pytest.raises(MessageError, match=r"at `\$.fuel_kg`"):  # encoded as null, refused on decode
        decode(encode(nan), UavStatus)


def test_parallel_lists_must_agree(world):
    _, state, _ = world
    d = json.loads(encode(state))
    d["uav_fuel"] = d["uav_fuel"][:-1]
    with pytest.raises(MessageError, match=r"`\$.uav_fuel` has 9 entries, `\$.uav_x` has 10"):
        decode(json.dumps(d), WorldState)
    d = json.loads(encode(state))
    d["uav_status"][3] = 11
    with pytest.raises(MessageError, match=r"at `\$.uav_status\[3\]`"):
        decode(json.dumps(d), WorldState)


def test_layout_carries_no_future_hotspots(world):
    layout, state, _ = world
    assert "hotspots" not in EpisodeLayout.__struct_fields__
    assert layout.hotspot_capacity == 8 + 9 + 10 and len(state.hotspot_id) == 8  # + kept for injected fires
