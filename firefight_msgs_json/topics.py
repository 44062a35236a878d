"""Where every message travels in the ROS 2 graph, and with which QoS: the topic map of
docs/interfaces.md, defined once.

Plain data, no ROS import: the nodes turn a `Qos` into an rclpy profile (`firefight_ros.qos`),
the tools and tests read the same table, and docs/interfaces.md lists it. Every message is JSON
in a `std_msgs/String`; `/clock` is a `rosgraph_msgs/Clock`.

    topics = TopicMap(scenario)                 # the UAVs' home bases come from the scenario
    topics.publications("ba_1")                 # the topics BA 1 publishes on
    topics.subscriptions("uav_3")               # the topics UAV 3's node subscribes to
    topics.topic_of(msg)                        # the topic a message goes out on

Receivers order each topic's messages by (`boot_id`, `seq`): a sender that restarts takes a larger
boot id (its start time in microseconds), so its first messages are not taken for old ones
(`firefight/runtime/inbox.py`).
"""

from __future__ import annotations

from dataclasses import dataclass

from firefight_msgs_json.messages import (BaSummary, BaTask, CcaAssignment, EpisodeLayout, Event, UavCommand,
                                          UavStatus, WorldState)

NAMESPACE = "/firefight"
CLOCK = "/clock"
STRING_TYPE = "std_msgs/msg/String"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
# A reader keeps this many samples it has not yet processed, so that a busy executor (all nodes in
# one process) never loses a step's message to a newer one; a late joiner still gets only the
# writer's `depth`.
READER_DEPTH = 32


# A node whose writer on a waited-for topic asserts no liveliness for this long is taken for dead,
# and its peers stop waiting for it (firefight/runtime/inbox.py): below the lockstep timeout (5 s), so a
# crashed base or CCA costs its peers one lease, not a timeout at each step it would have spoken.
PEER_LEASE_S = 2.0


@dataclass(frozen=True)
class Qos:
    """A topic's QoS: reliable or best effort, transient_local (latched: a late joiner gets the
    writer's last `depth` samples) or volatile, the writer's history depth, and why; `lease_s`:
    automatic liveliness with that lease (the topics a decision waits for), None the default."""
    reliable: bool
    transient_local: bool
    depth: int
    why: str
    lease_s: float | None = None

    def describe(self) -> str:
        return (f"{'reliable' if self.reliable else 'best effort'}, "
                f"{'transient_local' if self.transient_local else 'volatile'}, depth {self.depth}"
                + (f", liveliness lease {self.lease_s:g} s" if self.lease_s else ""))


LAYOUT_QOS = Qos(True, True, 1, "sent once per episode: a node that starts or restarts mid-episode must still get it")
WORLD_QOS = Qos(True, True, 1, "the latest world state is the whole situation, so a (re)started node resumes from it "
                               "alone")
EVENT_QOS = Qos(True, False, 10, "news of its step, for people watching; agents read E_t from the world state, so a "
                                 "late joiner needs no old events")
ASSIGNMENT_QOS = Qos(True, True, 1, "the complete hotspot -> base map in force: a (re)started base resumes from the "
                                    "last one; liveliness: the bases stop waiting for a dead CCA", PEER_LEASE_S)
TASK_QOS = Qos(True, True, 1, "the complete task in force: a restarted UAV node resumes from the last one; "
                              "liveliness: a UAV stops waiting for a dead base", PEER_LEASE_S)
SUMMARY_QOS = Qos(True, True, 1, "the CCA waits for each base's latest summary; a (re)started CCA gets every base's "
                                 "back; liveliness: the CCA stops waiting for a dead base", PEER_LEASE_S)
COMMAND_QOS = Qos(True, True, 1, "lockstep needs every command: one written before the simulator's reader matched "
                                 "(start-up, a restarted UAV node) is still delivered; a stale one is refused by its "
                                 "step tag")
STATUS_QOS = Qos(True, True, 1, "no decision waits for it, but it carries the task in force: a restarted base takes "
                                "its UAVs' tasks back from their latest status (its own task writers died with it)")
CLOCK_QOS = Qos(True, False, 1, "sim time for `use_sim_time` nodes, 10 s per step; only the latest matters; reliable "
                                "so that default-QoS and best-effort (rclpy's time source) subscribers both match")


# The simulator node's services: a stock type, so no interface package has to be built
# (docs/interfaces.md, 'Injected events'): one request parameter per field, one result (accepted, message).
SERVICE_TYPE = "rcl_interfaces/srv/SetParameters"
SERVICES = {"fire": f"{NAMESPACE}/sim/inject_fire", "failure": f"{NAMESPACE}/sim/inject_failure",
            "link": f"{NAMESPACE}/sim/inject_link", "reset": f"{NAMESPACE}/sim/reset"}


def layout_topic() -> str:
    return f"{NAMESPACE}/layout"


def world_topic() -> str:
    return f"{NAMESPACE}/world_state"


def events_topic() -> str:
    return f"{NAMESPACE}/events"


def assignment_topic() -> str:
    return f"{NAMESPACE}/cca/assignment"


def summary_topic(base: int) -> str:
    return f"{NAMESPACE}/ba_{base}/summary"


def task_topic(uav: int) -> str:
    return f"{NAMESPACE}/uav_{uav}/task"


def command_topic(uav: int) -> str:
    return f"{NAMESPACE}/uav_{uav}/command"


def status_topic(uav: int) -> str:
    return f"{NAMESPACE}/uav_{uav}/status"


@dataclass(frozen=True)
class Topic:
    name: str
    message: type | None        # the firefight message it carries; None for /clock
    qos: Qos
    publisher: str              # the agent name of its one publisher ("sim", "cca", "ba_1", "uav_3")
    subscribers: tuple[str, ...]

    @property
    def ros_type(self) -> str:
        return CLOCK_TYPE if self.message is None else STRING_TYPE


class TopicMap:
    """Every topic of one graph: the simulator, the CCA, `n_bases` bases and `n_uavs` UAVs, each UAV
    reporting to its home base."""

    def __init__(self, scenario):
        self.n_bases, self.n_uavs = scenario.n_bases, scenario.n_uavs
        self.home = scenario.uav_homes
        bases = tuple(f"ba_{j}" for j in range(self.n_bases))
        uavs = tuple(f"uav_{i}" for i in range(self.n_uavs))
        agents = ("cca",) + bases + uavs
        self.topics: list[Topic] = [
            Topic(CLOCK, None, CLOCK_QOS, "sim", agents),
            Topic(layout_topic(), EpisodeLayout, LAYOUT_QOS, "sim", agents),
            Topic(world_topic(), WorldState, WORLD_QOS, "sim", agents),
            Topic(events_topic(), Event, EVENT_QOS, "sim", ("cca",) + bases),
            Topic(assignment_topic(), CcaAssignment, ASSIGNMENT_QOS, "cca", bases),
        ]
        for j in range(self.n_bases):
            self.topics.append(Topic(summary_topic(j), BaSummary, SUMMARY_QOS, f"ba_{j}", ("cca",)))
        for i in range(self.n_uavs):
            ba = f"ba_{self.home[i]}"
            self.topics += [Topic(task_topic(i), BaTask, TASK_QOS, ba, (f"uav_{i}",)),
                            Topic(command_topic(i), UavCommand, COMMAND_QOS, f"uav_{i}", ("sim",)),
                            Topic(status_topic(i), UavStatus, STATUS_QOS, f"uav_{i}", (ba,))]
        self.by_name = {t.name: t for t in self.topics}

    def agents(self) -> list[str]:
        return ["sim", "cca"] + [f"ba_{j}" for j in range(self.n_bases)] + [f"uav_{i}" for i in range(self.n_uavs)]

    def publications(self, agent: str) -> list[Topic]:
        return [t for t in self.topics if t.publisher == agent]

    def subscriptions(self, agent: str) -> list[Topic]:
        return [t for t in self.topics if agent in t.subscribers]

    def firefight_topics(self) -> list[Topic]:
        """Every topic that carries a firefight JSON message (all but /clock)."""
        return [t for t in self.topics if t.message is not None]

    def topic_of(self, msg) -> str:
        """The topic a message is published on."""
        if isinstance(msg, EpisodeLayout):
            return layout_topic()
        if isinstance(msg, WorldState):
            return world_topic()
        if isinstance(msg, Event):
            return events_topic()
        if isinstance(msg, CcaAssignment):
            return assignment_topic()
        if isinstance(msg, BaSummary):
            return summary_topic(msg.base)
        if isinstance(msg, BaTask):
            return task_topic(msg.uav)
        if isinstance(msg, UavCommand):
            return command_topic(msg.uav)
        if isinstance(msg, UavStatus):
            return status_topic(msg.uav)
        raise TypeError(f"no topic for {type(msg).__name__}")
