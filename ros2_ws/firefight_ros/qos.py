"""The topic map's QoS (firefight_msgs_json/topics.py) as rclpy profiles."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from firefight_msgs_json.topics import READER_DEPTH, Qos


def profile(qos: Qos, reader: bool = False) -> QoSProfile:
    """A writer keeps `qos.depth` samples (what a late joiner gets); a reader queues up to
    READER_DEPTH unprocessed ones, so a busy executor never loses a step's message."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(qos.depth, READER_DEPTH) if reader else qos.depth,
        reliability=ReliabilityPolicy.RELIABLE if qos.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if qos.transient_local else DurabilityPolicy.VOLATILE,
    )
