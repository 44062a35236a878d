"""What the simulator node draws for RViz: one `visualization_msgs/MarkerArray` per step on
/firefight/markers, in the `map` frame (x east, y north, metres: REP 103; the map's south-west
corner at the origin), each array the whole picture, so a viewer that joins late needs only the
latest one (the topic is latched):

- bases (ns `bases`: grey cubes), water sources (`sources`: blue discs, their width and the label
  `Q 0.80` in `source_q` from their quality), no-fly zones (`nofly`: red outlines);
- hotspots (`hotspots`, id = hotspot id): spheres sized and coloured by intensity, yellow at 0 to
  red at twice the event threshold; a hotspot put out is deleted;
- UAVs (`uavs`, id = UAV id): coloured by status (STATUS_COLOURS); failed ones black or purple, and a
  UAV whose link to its base is cut magenta whatever it does;
- lines (`targets`): each UAV flying to or dropping on a hotspot, to that hotspot (the world state
  carries the macro-action's target, not the base's task).

The first array of an episode starts with a DELETEALL, so nothing of the last episode stays.
"""

from __future__ import annotations

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from firefight_msgs_json.messages import UAV_STATUS_NAMES, EpisodeLayout, WorldState
from firefight_msgs_json.topics import NAMESPACE, Qos
from sim_node import core as C
from sim_node.injections import link_name

MARKERS = f"{NAMESPACE}/markers"
MARKERS_QOS = Qos(True, True, 1, "each array is the whole picture: a viewer that joins late gets the latest one")
FRAME = "map"
KM = 1000.0  # the messages are in km, RViz in metres
ALTITUDE_M = 300.0  # UAVs drawn above the ground so that they are not hidden by the hotspots

STATUS_COLOURS = {  # (r, g, b) per UAV status
    "standby": (0.6, 0.6, 0.6), "waiting_takeoff": (0.8, 0.8, 0.8), "to_water": (0.3, 0.8, 1.0),
    "scooping": (0.0, 0.3, 1.0), "to_hotspot": (1.0, 0.55, 0.0), "at_hotspot": (1.0, 0.25, 0.0),
    "returning": (0.2, 0.8, 0.2), "holding": (1.0, 1.0, 0.3), "failed_returning": (0.05, 0.05, 0.05),
    "repairing": (0.35, 0.0, 0.45)}
LINK_LOST = (1.0, 0.0, 1.0)


def _colour(rgb, a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=float(rgb[0]), g=float(rgb[1]), b=float(rgb[2]), a=float(a))


def _point(x_km: float, y_km: float, z: float = 0.0) -> Point:
    return Point(x=float(x_km) * KM, y=float(y_km) * KM, z=float(z))


class MarkerScene:
    """Turns the layout and each world state into the MarkerArray to publish."""

    def __init__(self, event_threshold: float, dt_s: float):
        self.hot_max = 2.0 * event_threshold
        self.dt_s = dt_s
        self.layout: EpisodeLayout | None = None
        self.shown: set[int] = set()
        self.fresh = True

    def reset(self, layout: EpisodeLayout) -> None:
        self.layout, self.shown, self.fresh = layout, set(), True

    def _marker(self, stamp: Time, ns: str, mid: int, kind: int) -> Marker:
        m = Marker(ns=ns, id=int(mid), type=kind, action=Marker.ADD, lifetime=Duration())
        m.header.frame_id = FRAME
        m.header.stamp = stamp
        m.pose.orientation.w = 1.0
        return m

    def array(self, world: WorldState) -> MarkerArray:
        """The whole picture at this world state (the layout's `reset` first)."""
        lay = self.layout
        sim_s = world.step * self.dt_s
        stamp = Time(sec=int(sim_s), nanosec=int((sim_s % 1) * 1e9))
        out = []
        if self.fresh:
            clear = Marker(action=Marker.DELETEALL)
            clear.header.frame_id = FRAME
            out.append(clear)
            self.fresh = False
        for j, (x, y) in enumerate(lay.bases):
            m = self._marker(stamp, "bases", j, Marker.CUBE)
            m.pose.position = _point(x, y, 400.0)
            m.scale.x = m.scale.y = m.scale.z = 800.0
            m.color = _colour((0.5, 0.5, 0.55))
            out.append(m)
        for s, ((x, y), q) in enumerate(zip(lay.sources, lay.source_quality)):
            m = self._marker(stamp, "sources", s, Marker.CYLINDER)
            m.pose.position = _point(x, y, 5.0)
            m.scale.x = m.scale.y = 600.0 + 1400.0 * q
            m.scale.z = 10.0
            m.color = _colour((0.1, 0.4, 0.9), 0.8)
            label = self._marker(stamp, "source_q", s, Marker.TEXT_VIEW_FACING)
            label.pose.position = _point(x, y, 600.0)
            label.scale.z = 700.0
            label.color = _colour((1.0, 1.0, 1.0))
            label.text = f"Q {q:.2f}"
            out += [m, label]
        for p, polygon in enumerate(lay.nofly_polygons):
            m = self._marker(stamp, "nofly", p, Marker.LINE_STRIP)
            m.points = [_point(x, y, 20.0) for x, y in list(polygon) + list(polygon[:1])]
            m.scale.x = 200.0
            m.color = _colour((0.9, 0.1, 0.1))
            out.append(m)
        now = set()
        where = {}
        for k, x, y, intensity in zip(world.hotspot_id, world.hotspot_x, world.hotspot_y, world.hotspot_intensity):
            if intensity <= 0:  # put out (it stays in the world state at intensity 0)
                continue
            now.add(k)
            where[k] = (x, y)
            heat = min(1.0, intensity / self.hot_max)
            m = self._marker(stamp, "hotspots", k, Marker.SPHERE)
            m.pose.position = _point(x, y, 0.0)
            m.scale.x = m.scale.y = m.scale.z = 300.0 + 0.2 * intensity
            m.color = _colour((1.0, 1.0 - heat, 0.0), 0.85)
            out.append(m)
        for k in sorted(self.shown - now):
            gone = self._marker(stamp, "hotspots", k, Marker.SPHERE)
            gone.action = Marker.DELETE
            out.append(gone)
        self.shown = now
        cut = set(world.links_cut)
        lines = self._marker(stamp, "targets", 0, Marker.LINE_LIST)
        lines.scale.x = 120.0
        lines.color = _colour((1.0, 1.0, 1.0), 0.7)
        for i, (x, y) in enumerate(zip(world.uav_x, world.uav_y)):
            m = self._marker(stamp, "uavs", i, Marker.SPHERE)
            m.pose.position = _point(x, y, ALTITUDE_M)
            m.scale.x = m.scale.y = m.scale.z = 700.0
            status = UAV_STATUS_NAMES[world.uav_status[i]]
            lost = link_name(f"ba_{lay.uav_home[i]}", f"uav_{i}") in cut and not world.uav_failed[i]
            m.color = _colour(LINK_LOST if lost else STATUS_COLOURS[status])
            m.text = f"uav_{i}: {status}{' (link lost)' if lost else ''}"
            out.append(m)
            if world.uav_task[i] in (C.GOTO_HOTSPOT, C.DROP) and world.uav_target[i] in where:
                lines.points += [_point(x, y, ALTITUDE_M), _point(*where[world.uav_target[i]], 0.0)]
        if not lines.points:  # RViz refuses an empty line list: delete last step's instead
            lines.action = Marker.DELETE
        out.append(lines)
        return MarkerArray(markers=out)
