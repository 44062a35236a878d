"""Receivers order each stream of messages by (`boot_id`, `seq`).

A stream is one sender on one topic (DDS keeps a writer's order, not the order across writers).
A message whose (boot_id, seq) is not above the last one taken from its stream is a duplicate or
stale and is refused; a sender that restarts takes a larger boot id (its start time), so its first
messages, numbered from 1 again, are not taken for old ones. A receiver `take`s a message's stamp
only once it has accepted the message, so a message it refuses (out of range, another episode)
cannot move its stream on.
"""

from __future__ import annotations

import time

from firefight_msgs_json.messages import BaTask, Envelope


def new_boot_id() -> int:
    """A sender's boot id: its start time in microseconds, so a restarted sender's is larger."""
    return time.time_ns() // 1000


def stream_of(msg: Envelope) -> tuple:
    """(sender, schema, uav for a base's per-UAV task): one writer's topic."""
    return (msg.sender, msg.SCHEMA, msg.uav if isinstance(msg, BaTask) else None)


class StreamOrder:
    def __init__(self):
        self.last: dict[tuple, tuple[int, int]] = {}

    def check(self, msg: Envelope) -> str | None:
        """None if `msg` comes after the last message taken from its stream, else why it is refused."""
        stamp = (msg.boot_id, msg.seq)
        last = self.last.get(stream_of(msg))
        if last is not None and stamp <= last:
            what = "a duplicate" if stamp == last else ("from an earlier boot" if stamp[0] < last[0] else "stale")
            return (f"{msg.SCHEMA} from {msg.sender} (boot_id {msg.boot_id}, seq {msg.seq}) is {what}: "
                    f"already took boot_id {last[0]}, seq {last[1]}")
        return None

    def take(self, msg: Envelope) -> None:
        """Remember an accepted message as its stream's latest."""
        self.last[stream_of(msg)] = (msg.boot_id, msg.seq)

    def forget(self) -> None:
        self.last.clear()
