"""Typed JSON messages between the simulator and the three decision levels (no ROS import)."""

from firefight_msgs_json.messages import (MESSAGE_TYPES, UAV_STATUS_MAX, UAV_STATUS_NAMES, VERSION,
                                          BaSummary, BaTask, CcaAssignment, Envelope, EpisodeLayout,
                                          Event, MessageError, Outbox, UavCommand, UavStatus, WorldState,
                                          decode, encode)

__all__ = ["MESSAGE_TYPES", "UAV_STATUS_MAX", "UAV_STATUS_NAMES", "VERSION", "BaSummary", "BaTask",
           "CcaAssignment", "Envelope", "EpisodeLayout", "Event", "MessageError", "Outbox", "UavCommand",
           "UavStatus", "WorldState", "decode", "encode"]
