"""An agent behind a transport that does not order messages across senders: the ROS nodes' path.

The in-process bus (firefight/runtime/env.py) hands each agent its messages in the order of
docs/interfaces.md. Over DDS they arrive in any order across topics, so a node wraps its agent in
an `AgentInbox`, which

- decodes each message and refuses, with the reason, one that is malformed, a duplicate or stale
  (per stream, by (boot_id, seq): firefight_msgs_json/ordering.py), or that the agent refuses
  (another episode's, an index out of range); the agent's state is unchanged by a refused message;
- runs the emulated network under the agent (`LinkFilter`, firefight/runtime/links.py): a message sent
  over a link cut at its step is dropped before the agent sees it (one that comes before its step's
  world state waits for it), and the waiting rule below does not wait for a peer whose link is cut,
  nor for one the transport says is dead (`peer_lost`: its writer's QoS liveliness lapsed) until it
  is back (`peer_back`);
- holds the messages of an episode whose layout has not arrived yet, and starts the episode when
  it does;
- lets the agent decide at its current step exactly when the set of inputs it waits for is complete
  (docs/interfaces.md, 'What each agent waits for'), once per step, never on the final world state.
Because every message of that set is applied before the decision and no message from a later step
can exist before it, the agent decides on the same inputs as on the bus, whatever the arrival order.

An agent that joins mid-episode (a restarted node: the first world state it hears is not step 0)
first waits for the latched inputs of its upstream peers: a UAV its base's last task; a base the
CCA's last assignment and its UAVs' latest status, from which it takes their tasks back
(`BaseAgent.restore`); the CCA every base's latest summary. It stops waiting for a peer that stays
silent once PATIENCE newer world states have arrived (the simulator moved on without it). Its recurrent
state starts afresh. Such an agent cannot know whether the step before it joined had an event, so
for that one step it takes it had none.

    inbox = AgentInbox(agent)
    result = inbox.offer(data, WorldState)      # bytes of one message of the topic's type
    for msg in result.published: publish(msg)   # the agent decided: its messages, in order
    for severity, text in result.notes: log(severity, text)
"""

from __future__ import annotations

from dataclasses import dataclass, field

from firefight_msgs_json import (BaSummary, BaTask, CcaAssignment, EpisodeLayout, Event, MessageError, UavStatus,
                                 WorldState, decode)
from firefight_msgs_json.ordering import StreamOrder
from firefight.levels.agent import Agent, ba_decides, cca_decides
from firefight.runtime.links import LinkFilter

HELD_MAX = 256  # messages kept for an episode whose layout has not arrived (a late joiner's burst)
# A joining agent waits for its peers' latched messages while this many newer world states arrive
# (the simulator stepping on without it); DDS may take a few seconds to match a late joiner.
PATIENCE = 3


@dataclass
class Result:
    published: list = field(default_factory=list)  # the agent's messages, when it decided
    notes: list = field(default_factory=list)      # (severity "warn" | "info" | "debug", text)
    explanation: str = ""                          # what it decided and why (for debug logs)


class AgentInbox:
    def __init__(self, agent: Agent):
        self.agent = agent
        self.order = StreamOrder()
        self.episode: str | None = None
        self.held: list = []
        self.links = LinkFilter(agent.name)
        self.malformed = self.refused = 0  # messages dropped, with the reason logged
        self.cut_dropped = 0               # messages a cut link dropped
        self.lost: set[str] = set()        # peers the transport says are dead (liveliness)
        self.explain = True                # write Result.explanation (a node logging at debug level)
        self._new_episode()

    def _new_episode(self) -> None:
        self.links.reset()
        self.link_held: list = []  # messages whose step's world state (and cut set) has not arrived
        self.decided_step = -1
        self.done = False
        self.first_step: int | None = None   # the first world state's step this episode
        self.worlds_since_join = 0
        self.assignment_step = -1
        self.task_step = -1
        self.summary_step: dict[int, int] = {}
        self.statuses: dict[int, UavStatus] = {}  # each UAV's latest, for a base that joins mid-episode
        self.ba_last = -1          # the last step at which the BAs decided, up to the current one
        self.ba_last_before = -1   # ... strictly before the current one

    @property
    def joining(self) -> bool:
        """Joined this episode mid-way and has not decided yet."""
        return self.first_step is not None and self.first_step > 0 and self.decided_step < 0

    # ------------------------------------------------------------------ intake
    def offer(self, data: bytes | str, kind: type) -> Result:
        """One message as received on a topic of type `kind`."""
        result = Result()
        try:
            msg = decode(data, kind)
        except MessageError as e:
            self.malformed += 1
            result.notes.append(("warn", f"{self.agent.name}: dropped a message: {e}"))
            return result
        self._take(msg, result)
        self._decide_if_ready(result)
        return result

    def _in_order(self, msg, result: Result) -> bool:
        why = self.order.check(msg)
        if why:
            self.refused += 1
            result.notes.append(("warn", f"{self.agent.name}: dropped {why}"))
        return why is None

    def _take(self, msg, result: Result) -> None:
        if not self._in_order(msg, result):
            return
        if isinstance(msg, EpisodeLayout):
            self._start(msg, result)
            return
        if msg.episode_id != self.episode:
            self.held = (self.held + [msg])[-HELD_MAX:]
            result.notes.append(("debug", f"{self.agent.name}: holding {msg.SCHEMA} of episode {msg.episode_id!r} "
                                          f"until its layout arrives"))
            return
        self._apply(msg, result)

    def _start(self, layout: EpisodeLayout, result: Result) -> None:
        try:
            self.agent.reset(layout)
        except ValueError as e:
            self.refused += 1
            result.notes.append(("warn", f"{self.agent.name}: refused layout {layout.episode_id!r}: {e}"))
            return
        self.order.take(layout)
        self.episode = layout.episode_id
        self._new_episode()
        result.notes.append(("info", f"{self.agent.name}: episode {layout.episode_id} (seed {layout.seed})"))
        held = [m for m in self.held if m.episode_id == layout.episode_id]
        self.held = []
        worlds = [m for m in held if isinstance(m, WorldState)]
        latest = max(worlds, key=lambda m: m.step, default=None)  # older ones are history: none is decided on
        for m in ([latest] if latest else []) + sorted((m for m in held if not isinstance(m, WorldState)),
                                                        key=lambda m: m.step):
            self._apply(m, result)

    def _apply(self, msg, result: Result) -> None:
        a = self.agent
        if not self._in_order(msg, result):  # again: two copies may have been held
            return
        if isinstance(msg, WorldState):
            if msg.step <= a.t:
                self.refused += 1
                result.notes.append(("warn", f"{a.name}: dropped world state of step {msg.step}, "
                                             f"already at step {a.t}"))
                return
            if a.t >= 0 and msg.step > a.t + 1:
                result.notes.append(("warn", f"{a.name}: world states of steps {a.t + 1}..{msg.step - 1} never "
                                             f"arrived; taking step {msg.step - 1} as event-free"))
        elif isinstance(msg, Event):  # agents read E_t from the world state; kept for the logs
            self.order.take(msg)
            result.notes.append(("debug", f"{a.name}: event at step {msg.step}: {', '.join(msg.causes)}"))
            return
        elif self._cut_off(msg, result):
            return
        try:
            a.receive(msg)
            if isinstance(msg, UavStatus) and self.joining and hasattr(a, "restore"):
                a.restore(msg)
        except ValueError as e:
            self.refused += 1
            result.notes.append(("warn", f"{a.name}: refused {msg.SCHEMA} from {msg.sender}: {e}"))
            return
        self.order.take(msg)
        if isinstance(msg, WorldState):
            self._world(msg)
            self.links.world(msg)
            held, self.link_held = self.link_held, []
            for m in sorted(held, key=lambda m: m.step):  # judged now that their step's cuts are known
                self._apply(m, result)
        elif isinstance(msg, CcaAssignment):
            self.assignment_step = max(self.assignment_step, msg.step)
        elif isinstance(msg, BaTask):
            self.task_step = max(self.task_step, msg.step)
        elif isinstance(msg, BaSummary):
            self.summary_step[msg.base] = max(self.summary_step.get(msg.base, -1), msg.step)
        elif isinstance(msg, UavStatus):
            self.statuses[msg.uav] = msg

    def _cut_off(self, msg, result: Result) -> bool:
        """The link filter: True when the message is held for its step's world state or dropped by
        a cut link (the agent never sees it)."""
        cut = self.links.cut(msg.sender, msg.step)
        if cut is None:
            self.link_held = (self.link_held + [msg])[-HELD_MAX:]
        elif cut:
            self.cut_dropped += 1
            result.notes.append(("debug", f"{self.agent.name}: link to {msg.sender} cut: dropped {msg.SCHEMA} "
                                          f"of step {msg.step}"))
        return cut is not False

    def _world(self, msg: WorldState) -> None:
        a, iv = self.agent, self.agent.levels.intervals
        self.done = msg.done
        if self.first_step is None:
            self.first_step = msg.step
            if msg.step > 0:  # joined mid-episode: the last regular BA step before it
                self.ba_last = (msg.step - 1) // iv.ba_steps * iv.ba_steps
                if hasattr(a, "restore"):  # statuses heard before this world state
                    for status in self.statuses.values():
                        a.restore(status)
        elif self.joining:
            self.worlds_since_join += 1
        self.ba_last_before = self.ba_last
        if ba_decides(iv, a.t, a.event, a.event_before):
            self.ba_last = a.t

    # ------------------------------------------------------------------ dead peers
    def peer_lost(self, peer: str) -> Result:
        """The transport lost `peer` (its writer's liveliness lapsed): stop waiting for it, and
        decide now if that was all the agent waited for."""
        result = Result()
        if peer not in self.lost:
            self.lost.add(peer)
            result.notes.append(("warn", f"{self.agent.name}: {peer} lost (liveliness): not waiting for it"))
            self._decide_if_ready(result)
        return result

    def peer_back(self, peer: str) -> Result:
        result = Result()
        if peer in self.lost:
            self.lost.discard(peer)
            result.notes.append(("info", f"{self.agent.name}: {peer} is back"))
        return result

    # ------------------------------------------------------------------ deciding
    def ready(self) -> bool:
        """Is the agent's input for its current step complete (docs/interfaces.md)?"""
        a = self.agent
        if self.episode is None or a.t < 0 or self.done or self.decided_step >= a.t:
            return False
        iv = a.levels.intervals
        patient = self.joining and self.worlds_since_join < PATIENCE  # still waiting for latched inputs
        gave_up = self.joining and self.worlds_since_join >= PATIENCE
        cut = self._silent
        if a.level == "ua":
            if (ba_decides(iv, a.t, a.event, a.event_before) and self.task_step < a.t
                    and not cut(f"ba_{a.home}", a.t)):
                return False
            return not (patient and self.task_step < 0)
        if not a.deciding():
            return False
        if a.level == "ba":
            if cca_decides(iv, a.t, a.event) and self.assignment_step < a.t and not cut("cca", a.t):
                return False
            return not (patient and (self.assignment_step < 0 or not set(a.mine.tolist()) <= set(self.statuses)))
        # the CCA: every base's summary of the last BA decision before this step
        bases = range(a.n_bases)
        if gave_up:
            return True
        s = self.ba_last_before
        if s >= 0 and any(self.summary_step.get(j, -1) < s and not cut(f"ba_{j}", s) for j in bases):
            return False
        return not (patient and any(j not in self.summary_step for j in bases))

    def _silent(self, peer: str, step: int) -> bool:
        """No message from `peer` will come for `step`: its link is cut then, or it is lost."""
        return peer in self.lost or bool(self.links.cut(peer, step))

    def _decide_if_ready(self, result: Result) -> None:
        if not self.ready():
            return
        a = self.agent
        turn = a.observe()
        if turn is None:
            return
        result.notes += [("info", note) for note in a.fallback_notes]
        action = a.choose(turn)
        result.published = a.act(action)
        self.decided_step = a.t
        if self.explain:
            result.explanation = explain(a, turn, action, result.published)


# ---------------------------------------------------------------------- debug explanations
MACRO_NAMES = ("goto_water", "scoop", "goto_hotspot", "drop", "return")
KIND_NAMES = {-1: "continue", 0: "goto_water", 1: "scoop", 2: "goto_hotspot", 3: "drop", 4: "return"}


def explain(agent, turn, action, published) -> str:
    """One line: what the agent decided at this step and on what grounds."""
    t = agent.t
    policy = type(agent.policy).__name__ if agent.policy is not None else "no policy"
    if agent.level == "ua":
        cmd = published[0]
        feasible = [MACRO_NAMES[k] for k in range(5) if turn.mask[k]]
        chose = "nothing feasible, continue" if action is None else MACRO_NAMES[action[0]]
        return (f"step {t}: task hotspot {agent.task}; feasible {feasible or 'none'}; {policy} chose {chose} -> "
                f"command {KIND_NAMES[cmd.kind]} target {cmd.target}")
    if agent.level == "ba":
        if action is None:
            return (f"step {t}: null action: {agent.n_avail} available UAVs, pending hotspots "
                    f"{agent.pending.tolist()}; tasks in force {agent.tasks[agent.mine].tolist()}")
        u, h = action
        return (f"step {t}: {policy} tasked uav_{agent.uav_slot[u]} with hotspot {agent.hot_slot[h]} (of pending "
                f"{agent.pending.tolist()}, {agent.n_avail} available); tasks in force "
                f"{agent.tasks[agent.mine].tolist()}")
    msg = published[0]
    pairs = ", ".join(f"{k}->ba_{b}" for k, b in zip(msg.hotspot_id, msg.base))
    why = "nothing to assign" if action is None else f"{policy} over {int(turn.mask.reshape(-1, agent.caps.bases).any(1).sum())} slots"
    return f"step {t}{' (event)' if agent.event else ''}: {why}; assignment in force {pairs or 'empty'}"
