"""The topic map's QoS (firefight_msgs_json/topics.py) as rclpy profiles."""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

from firefight_msgs_json.topics import READER_DEPTH, Qos


def profile(qos: Qos, reader: bool = False) -> QoSProfile:
    """A writer keeps `qos.depth` samples (what a late joiner gets); a reader queues up to
    READER_DEPTH unprocessed ones, so a busy executor never loses a step's message. With a lease,
    writer and reader both ask for automatic liveliness with it (a default-QoS reader, as
    `ros2 topic echo` makes, still matches: it asks for an infinite lease)."""
    out = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(qos.depth, READER_DEPTH) if reader else qos.depth,
        reliability=ReliabilityPolicy.RELIABLE if qos.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if qos.transient_local else DurabilityPolicy.VOLATILE,
    )
    if qos.lease_s:
        out.liveliness = LivelinessPolicy.AUTOMATIC
        out.liveliness_lease_duration = Duration(seconds=qos.lease_s)
    return out
