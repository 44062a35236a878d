"""What the simulator node draws for RViz (firefight_ros/markers.py), from the messages of an
in-process episode with a cut link and a failure: the whole picture in every array, a DELETEALL
only at the start of an episode, hotspots sized and coloured by intensity and deleted once out,
UAVs coloured by state with failed and link-lost ones distinct, and UAV -> hotspot lines."""

import pytest

pytest.importorskip("visualization_msgs")

from firefight_msgs_json import EpisodeLayout, WorldState  # noqa: E402
from firefight_ros.markers import FRAME, LINK_LOST, STATUS_COLOURS, MarkerScene  # noqa: E402
from firefight.runtime.env import LEVELS, HierarchicalEnv  # noqa: E402
from firefight.runtime.runner import scripted  # noqa: E402
from sim_node.injections import parse_injections  # noqa: E402
from sim_node.scenario import load_scenario  # noqa: E402
from visualization_msgs.msg import Marker  # noqa: E402


def rgb(m):
    return (round(m.color.r, 3), round(m.color.g, 3), round(m.color.b, 3))


def test_the_marker_array_draws_the_layout_the_fires_and_each_uav_by_state():
    sc = load_scenario("static")
    items = [{"link": {"action": "cut", "base": 0, "peer": "uav_1", "at_step": 5}},
             {"failure": {"uav": 5, "repair_steps": 30, "at_step": 8}}]
    env = HierarchicalEnv(sc, injections=parse_injections(items, sc))
    method = scripted(env.caps)
    env.use(method.policies, method.greedy)
    env.reset(0)
    scene = MarkerScene(sc.events.new_hotspot_intensity, sc.time.dt_s)
    arrays, worlds = [], []
    while not env.done:
        for m in env.log.messages:
            if isinstance(m, EpisodeLayout):
                scene.reset(m)
                layout = m
            elif isinstance(m, WorldState):
                arrays.append(scene.array(m))
                worlds.append(m)
        for level in LEVELS:
            agents = env.agents[level]
            env.act(level, {t.agent: agents[t.agent].choose(t) for t in env.observe(level)})
    assert [m.action for m in arrays[0].markers[:1]] == [Marker.DELETEALL]
    assert not any(m.action == Marker.DELETEALL for a in arrays[1:] for m in a.markers)
    for world, array in zip(worlds, arrays):
        by_ns = {}
        for m in array.markers:
            if m.action != Marker.DELETEALL:
                assert m.header.frame_id == FRAME and m.header.stamp.sec == world.step * 10
                by_ns.setdefault(m.ns, []).append(m)
        assert len(by_ns["bases"]) == len(layout.bases) and len(by_ns["sources"]) == len(layout.sources)
        assert [m.text for m in by_ns["source_q"]] == [f"Q {q:.2f}" for q in layout.source_quality]
        assert len(by_ns["nofly"]) == len(layout.nofly_polygons)
        shown = [m for m in by_ns.get("hotspots", []) if m.action == Marker.ADD]
        burning = {k: i for k, i in zip(world.hotspot_id, world.hotspot_intensity) if i > 0}
        assert sorted(m.id for m in shown) == sorted(burning)
        for m in shown:
            assert m.scale.x == pytest.approx(300.0 + 0.2 * burning[m.id])
        uavs = sorted(by_ns["uavs"], key=lambda m: m.id)
        assert [m.id for m in uavs] == list(range(sc.n_uavs))
        assert (rgb(uavs[1]) == LINK_LOST) == (world.step >= 5)  # its link to base 0 is cut from step 5
        if world.uav_failed[5]:
            assert rgb(uavs[5]) in (STATUS_COLOURS["failed_returning"], STATUS_COLOURS["repairing"])
        lines = by_ns["targets"][0]
        assert len(lines.points) % 2 == 0 and (lines.action == Marker.DELETE) == (not lines.points)
    assert any(worlds[t].uav_failed[5] for t in range(len(worlds)))
    gone = [m.id for a in arrays for m in a.markers if m.ns == "hotspots" and m.action == Marker.DELETE]
    out = [k for k, i in zip(worlds[-1].hotspot_id, worlds[-1].hotspot_intensity) if i <= 0]
    assert out and sorted(gone) == sorted(out)  # every hotspot put out is deleted, once
    assert any(a.markers[-1].points for a in arrays)  # somebody flew to a hotspot
