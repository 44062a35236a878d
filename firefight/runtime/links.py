"""Cut links (paper §4.2): what a cut drops, and which decisions then run on their fallback.

A link joins two agents (the CCA and BA j, or BA j and one of its UAVs; `sim_node/injections.py`
names them "ba_1|cca"). The simulator host applies a link injection from its step on and names the
links cut in every world state (`WorldState.links_cut`); a message sent at step s over a link cut
at step s is not delivered, both ways. Two transports apply that one rule:

- the in-process bus (firefight/runtime/env.py) drops the message at routing;
- on the node graph every receiver runs a `LinkFilter` under its inbox (firefight/runtime/inbox.py): it
  reads the cut set from the world states and drops what a cut link carries before the agent or
  the waiting rule sees it. The agents never read `links_cut`; like a real outage, a cut shows to
  them only as a message that does not come. The inbox learns from the filter that no message from
  that peer will come for that step, as QoS liveliness would tell it of a dead peer, and stops
  waiting for it; so a cut graph decides on the inputs of the cut bus, step for step.

What the agents then do is the last valid command (paper §4.2): a base cut off from the CCA keeps
allocating within the assignment it last heard; a UAV cut off from its base keeps its last task, and
goes home when the simulator's fuel rule no longer accepts a sortie; the CCA reads a cut base's
last summary. Each agent notes every such decision (`Agent.fallback`), and `FallbackCounter`
counts them from the schedule for the metrics (`link_fallbacks`), the same on either transport.
"""

from __future__ import annotations

from firefight_msgs_json import BaSummary, BaTask, CcaAssignment, EpisodeLayout, Event, UavCommand, UavStatus, WorldState
from firefight.levels.agent import ba_decides, cca_decides
from sim_node.injections import link_name, uav_base

FALLBACK_KINDS = ("ba_kept_assignment", "uav_kept_task", "cca_kept_summary")


def receivers(msg, n_bases: int, n_uav: int) -> list[str]:
    """Who hears a message (docs/interfaces.md, the topic map)."""
    if isinstance(msg, (EpisodeLayout, WorldState)):
        return ["cca", *(f"ba_{j}" for j in range(n_bases)), *(f"uav_{i}" for i in range(n_uav))]
    if isinstance(msg, Event):
        return ["cca", *(f"ba_{j}" for j in range(n_bases))]
    if isinstance(msg, CcaAssignment):
        return [f"ba_{j}" for j in range(n_bases)]
    if isinstance(msg, BaSummary):
        return ["cca"]
    if isinstance(msg, BaTask):
        return [f"uav_{msg.uav}"]
    if isinstance(msg, UavStatus):
        return [f"ba_{msg.base}"]
    if isinstance(msg, UavCommand):
        return ["sim"]
    raise TypeError(f"no route for {type(msg).__name__}")


class LinkFilter:
    """One receiver's side of the emulated network: which of its peers' messages a cut drops,
    judged at the step the message was sent."""
    KEEP = 32  # steps of cut sets kept: the CCA judges summaries of a few steps back

    def __init__(self, me: str):
        self.me = me
        self.reset()

    def reset(self) -> None:
        self.cut_at: dict[int, frozenset] = {}  # step -> this receiver's peers cut then

    def world(self, msg: WorldState) -> None:
        peers = set()
        for name in msg.links_cut:
            a, _, b = name.partition("|")
            if self.me in (a, b):
                peers.add(b if a == self.me else a)
        self.cut_at[msg.step] = frozenset(peers)
        for old in [s for s in self.cut_at if s < msg.step - self.KEEP]:
            del self.cut_at[old]

    def cut(self, peer: str, step: int) -> bool | None:
        """Is the link to `peer` cut at `step`? None while that step's world state has not arrived.
        A message older than every world state heard (latched, to a node that joins) is judged on
        the oldest one: it is delivered now."""
        if step in self.cut_at:
            return peer in self.cut_at[step]
        if not self.cut_at or step > max(self.cut_at):
            return None
        return peer in self.cut_at[min(self.cut_at)]


class FallbackCounter:
    """From the schedule and the cuts, which agents decide at a step without an input a cut link
    dropped (they then keep the last one); the metrics' `link_fallbacks`. Fed every world state in
    order."""

    def __init__(self, levels, scenario):
        self.iv = levels.intervals
        self.n_bases = scenario.n_bases
        self.home = [uav_base(scenario, i) for i in range(scenario.n_uavs)]
        self.reset()

    def reset(self) -> None:
        self.counts = dict.fromkeys(FALLBACK_KINDS, 0)
        self.t, self.event, self.event_before = -1, False, False
        self.cut: set[str] = set()
        self.ba_last, self.ba_last_cut = -1, set()  # the last BA decision step before this one, its cuts

    def world(self, msg: WorldState) -> list[tuple[str, str]]:
        """(agent, peer) for each fallback at this world state's step."""
        if self.t >= 0 and ba_decides(self.iv, self.t, self.event, self.event_before):
            self.ba_last, self.ba_last_cut = self.t, self.cut
        self.event_before, self.event, self.t = self.event, bool(msg.events), msg.step
        cut = self.cut = set(msg.links_cut)
        if msg.done:
            return []
        out = []
        if cca_decides(self.iv, self.t, self.event):
            for j in range(self.n_bases):
                if link_name("cca", f"ba_{j}") in cut:
                    out.append((f"ba_{j}", "cca"))
                    self.counts["ba_kept_assignment"] += 1
                if self.ba_last >= 0 and link_name("cca", f"ba_{j}") in self.ba_last_cut:
                    out.append(("cca", f"ba_{j}"))
                    self.counts["cca_kept_summary"] += 1
        if ba_decides(self.iv, self.t, self.event, self.event_before):
            for i, j in enumerate(self.home):
                if link_name(f"ba_{j}", f"uav_{i}") in cut:
                    out.append((f"uav_{i}", f"ba_{j}"))
                    self.counts["uav_kept_task"] += 1
        return out
