"""What the three levels' agents share: the decision schedule, a decision point (`Turn`), masked
head sampling, and the `Agent` base class.

An agent hears and speaks only messages (firefight_msgs_json). It is built once with its scenario,
the levels' configuration and a policy; `reset(layout)` starts an episode from the EpisodeLayout
message; `receive(msg)` takes in what it subscribes to; at each step it may decide:

    turn = agent.observe()         # None when it does not decide at this step
    action = agent.choose(turn)    # its own policy, recurrent state and generator (or a trainer's)
    out = agent.act(action)        # the messages it publishes

It holds only its own state: its world view (rebuilt from the layout and world-state messages),
its recurrent state, the commands in force and what it last heard. docs/interfaces.md gives the
topic map and, per agent and step, the messages it waits for before it decides.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firefight_msgs_json import EpisodeLayout, Outbox, WorldState
from firefight.levels.config import Intervals, Levels
from sim_node.scenario import Scenario
from sim_node.view import WorldView

LEVEL_ID = {"cca": 0, "ba": 1, "ua": 2}
N_MACRO = 5  # the UA's macro-action head (uav_node/ua.py); its source head follows


def cca_decides(iv: Intervals, t: int, event: bool) -> bool:
    """Paper §3.1, §4.4: the CCA every `cca_steps`, and at once on an event (E_t = 1)."""
    return t % iv.cca_steps == 0 or event


def ba_decides(iv: Intervals, t: int, event: bool, event_before: bool) -> bool:
    """Paper §3.1, §4.4: each BA every `ba_steps`, and at an event step and the step after it (the
    interval 'temporarily reduced from 20 s to 10 s'; docs/assumptions.md)."""
    return t % iv.ba_steps == 0 or event or event_before


@dataclass
class Turn:
    """One agent's decision point: what it sees and what it may choose."""
    level: str
    agent: int
    obs: np.ndarray
    mask: np.ndarray     # bool, over the level's concatenated heads
    null: bool           # nothing is feasible: the null action is taken without sampling


def masked_pick(logits: np.ndarray, mask: np.ndarray, rng: np.random.Generator | None) -> tuple[int, float]:
    """Sample (or argmax when rng is None) one head; returns (index, log-probability)."""
    z = np.where(mask, logits.astype(np.float64), -np.inf)
    z = z - z.max()
    p = np.exp(z)
    p /= p.sum()
    if rng is None:
        k = int(np.argmax(np.where(mask, logits, -np.inf)))
    else:
        k = int(np.searchsorted(np.cumsum(p), rng.random() * p.sum(), side="right"))
        k = min(k, len(p) - 1)
        while not mask[k]:  # guard against rounding at the cumulative sum's edges
            k -= 1
    return k, float(np.log(p[k]))


def select(turn: Turn, logits: np.ndarray, caps, rng) -> tuple[object, float]:
    """Turn a level's logits into its structured action and joint log-probability (the sum over
    the applicable heads, paper §4.1). CCA: an int array (K,) of base per hotspot slot, -1 where
    the slot is empty; BA: (uav slot, hotspot slot); UA: (macro, source slot); None when null."""
    if turn.null:
        return None, 0.0
    m = turn.mask
    if turn.level == "cca":
        K, M = caps.hotspots, caps.bases
        action = np.full(K, -1, np.int64)
        logp = 0.0
        for s in range(K):
            head = m[s * M:(s + 1) * M]
            if head.any():
                action[s], lp = masked_pick(logits[s * M:(s + 1) * M], head, rng)
                logp += lp
        return action, logp
    if turn.level == "ba":
        n = caps.ba_uavs
        u, lu = masked_pick(logits[:n], m[:n], rng)
        h, lh = masked_pick(logits[n:], m[n:], rng)
        return (u, h), lu + lh
    macro, lm = masked_pick(logits[:N_MACRO], m[:N_MACRO], rng)
    if macro == 0:  # goto_water: the source head applies
        src, ls = masked_pick(logits[N_MACRO:], m[N_MACRO:], rng)
        return (macro, src), lm + ls
    return (macro, 0), lm


def agent_rng(seed: int, level: str, agent: int) -> np.random.Generator:
    """The sampling generator of one agent in the episode of layout seed `seed`."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, 7, LEVEL_ID[level], agent])))


class Agent:
    """The parts every level's agent shares. Subclasses set `level` and implement `observe`,
    `act`, and the handling of their own subscriptions in `receive`."""
    level = ""

    def __init__(self, name: str, agent_id: int, scenario: Scenario, levels: Levels, policy=None,
                 greedy: bool = True, boot_id: int = 1):
        self.name = name  # the sender name, and the ROS namespace of its node
        self.id = agent_id
        self.scenario = scenario
        self.levels = levels
        self.caps = levels.capacities_for(scenario.name)
        self.policy = policy
        self.greedy = greedy
        self.outbox = Outbox(self.name, boot_id)
        self.view = WorldView(scenario)
        self.state = None
        self.rng = None
        self.seed = -1
        self.t = -1
        self.event = self.event_before = False
        self.turn: Turn | None = None
        self.fallbacks = 0                 # decisions this episode without an input that did not come
        self.fallback_notes: list[str] = []  # this step's, for the node's log

    def reset(self, layout: EpisodeLayout) -> None:
        """A new episode: the view from the layout; recurrent state and generator afresh."""
        self.view.load(layout)
        self.seed = layout.seed
        self.t = -1
        self.event = self.event_before = False
        self.turn = None
        self.fallbacks = 0
        self.fallback_notes = []
        self.state = self.policy.initial_state(1) if self.policy is not None else None
        self.rng = None if self.greedy else agent_rng(layout.seed, self.level, self.id)

    def receive_world(self, msg: WorldState) -> None:
        """The world state of a new step (every agent subscribes to it)."""
        self.view.update(msg)
        self.event_before = self.event if msg.step == self.t + 1 else False
        self.event = bool(msg.events)
        self.t = msg.step
        self.turn = None
        self.fallback_notes = []

    def fallback(self, note: str) -> None:
        """It decides without an input its schedule expects (a cut link, a dead peer): the last
        valid command stays in force (paper §4.2, firefight/runtime/links.py)."""
        self.fallbacks += 1
        self.fallback_notes.append(f"{self.name}: fallback at step {self.t}: {note}")

    def choose(self, turn: Turn):
        """This agent's own policy on its turn: masked heads, sampled with its generator or
        argmax when greedy; its recurrent state carried."""
        if turn.null:
            return None
        logits, self.state = self.policy(turn.obs[None], turn.mask[None], self.state)
        action, _ = select(turn, np.asarray(logits)[0], self.caps, self.rng)
        return action

    def check(self, action) -> None:
        """Raise ValueError, naming the agent, unless `action` is allowed on this turn's mask."""
        raise NotImplementedError

    def decide(self) -> list:
        """observe -> choose -> act with its own policy: the node's path. [] when not deciding."""
        turn = self.observe()
        if turn is None:
            return []
        return self.act(self.choose(turn))

    def _turn_for_action(self, action) -> Turn:
        turn = self.turn
        if turn is None:
            raise ValueError(f"{self.name}: not deciding at step {self.t}")
        if action is None and not turn.null:
            raise ValueError(f"{self.name}: the null action is only for turns with nothing feasible")
        if action is not None and turn.null:
            raise ValueError(f"{self.name}: nothing is feasible, the action must be None")
        return turn
