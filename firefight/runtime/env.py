"""The hierarchy as an environment: a message bus over the simulator host and the agents.

    env = HierarchicalEnv(load_scenario("static"))
    env.reset(seed=0)
    while not env.done:
        for level in LEVELS:                       # "cca", "ba", "ua", in this order
            turns = env.observe(level)             # the agents of that level deciding now
            env.act(level, {t.agent: my_policy(t) for t in turns})   # the last act steps the sim
        env.rewards                                # this step's reward per level and agent

Each agent (command_center_node/, base_node/, uav_node/) hears and speaks only messages; the
simulator host (sim_node/host.py) publishes the layout, world states and events and steps from the
UAVs' commands. This class routes every message to its subscribers in the order of
docs/interfaces.md, the topic map the ROS graph carries unchanged, and drops the messages of a
link the host says is cut (an injected `link` item: firefight/runtime/links.py). The rewards and the
critic input are centralised (CTDE, paper §4.3): they read the true simulator and the agents'
records; the agents never do.

An action is, per level: CCA an int array (K,) of base per hotspot slot (-1 for empty slots); BA a
pair (uav slot, hotspot slot) or None for the null action; UA a pair (macro, source slot) or None.
`run_hierarchy` (firefight/runtime/runner.py) lets each agent choose with its own policy instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from base_node.agent import BaseAgent
from command_center_node.agent import CommandCentreAgent
from firefight_msgs_json import EpisodeLayout, Event, UavCommand, WorldState
from firefight.levels.agent import Turn
from firefight.runtime.centralised import RewardModel, critic_input
from firefight.levels.config import Levels, check_fits, load_levels
from firefight.runtime.links import FallbackCounter, receivers
from sim_node.host import SimulatorHost
from sim_node.injections import link_name
from sim_node.scenario import Scenario
from uav_node.agent import UavAgent

LEVELS = ("cca", "ba", "ua")
__all__ = ["LEVELS", "HierarchicalEnv", "StepLog", "Turn"]


@dataclass
class StepLog:
    step: int
    decided: dict = field(default_factory=dict)     # level -> agents that decided
    actions: dict = field(default_factory=dict)     # level -> {agent: action}
    messages: list = field(default_factory=list)    # every message published in this step, in order
    dropped: list = field(default_factory=list)     # (message, receiver) not delivered: a cut link
    commands: np.ndarray | None = None


class HierarchicalEnv:
    def __init__(self, scenario: Scenario, levels: Levels | None = None, flight_mode: str = "planned",
                 injections=()):
        self.scenario = scenario
        self.levels = levels or load_levels()
        self.caps = self.levels.capacities_for(scenario.name)
        check_fits(self.caps, scenario)
        self.host = SimulatorHost(scenario, flight_mode, injections=injections)
        self.sim = self.host.sim  # the truth: read by the rewards and the critic only
        self.n_bases, self.n_uav, self.n_hot = scenario.n_bases, scenario.n_uavs, scenario.n_hotspots_total
        self.cca = CommandCentreAgent(scenario, self.levels)
        self.bas = [BaseAgent(j, scenario, self.levels) for j in range(self.n_bases)]
        self.uas = [UavAgent(i, scenario, self.levels) for i in range(self.n_uav)]
        self.agents = {"cca": [self.cca], "ba": self.bas, "ua": self.uas}
        self.home = self.sim.home
        self.reward_model = RewardModel(self.levels, scenario)
        self.by_name = {a.name: a for a in (self.cca, *self.bas, *self.uas)}
        self.fallbacks = FallbackCounter(self.levels, scenario)
        self.done = True

    def use(self, policies: dict, greedy: bool) -> None:
        """Give every agent its level's policy (for `Agent.choose`); takes effect at reset. A level's
        entry is one policy for all its agents, or a list with one per agent (independent actors,
        or one loaded TorchScript module per agent as each node holds its own)."""
        for level, agents in self.agents.items():
            for a in agents:
                p = policies[level]
                a.policy, a.greedy = (p[a.id] if isinstance(p, (list, tuple)) else p), greedy

    # ------------------------------------------------------------------ routing
    def _publish(self, msgs: list) -> None:
        """Deliver in the order of docs/interfaces.md; a message over a link cut at this step is
        dropped (firefight/runtime/links.py) and logged."""
        for msg in msgs:
            self.log.messages.append(msg)
            if isinstance(msg, WorldState):
                self.fallbacks.world(msg)
            for name in receivers(msg, self.n_bases, self.n_uav):
                if self.host.links_cut and link_name(msg.sender, name) in self.host.links_cut:
                    self.log.dropped.append((msg, name))
                elif name == "sim":
                    self._commands.append(msg)
                elif isinstance(msg, EpisodeLayout):
                    self.by_name[name].reset(msg)
                elif not isinstance(msg, Event):  # agents read E_t from the world state itself
                    self.by_name[name].receive(msg)

    # ------------------------------------------------------------------ episode
    def reset(self, seed: int) -> None:
        self.seed = seed
        self.fallbacks.reset()
        self.rewards = {"cca": 0.0, "ba": np.zeros(self.n_bases), "ua": np.zeros(self.n_uav)}
        self.log = StepLog(0)
        self.done = False
        self._begin_step(self.host.reset(seed))

    def _begin_step(self, published: list) -> None:
        self.log = StepLog(self.host.t)
        self._commands: list[UavCommand] = []
        self._publish(published)
        self.turns: dict = {}
        self._pre = self._snapshot()

    @property
    def t(self) -> int:
        return self.log.step

    @property
    def assigned(self) -> np.ndarray:
        """The CCA's assignment in force (hotspot -> base, -1 none)."""
        return self.cca.assigned

    @property
    def tasks(self) -> np.ndarray:
        """Each UAV's task as its base holds it (hotspot, -1 none)."""
        return np.array([self.bas[self.home[i]].tasks[i] for i in range(self.n_uav)], np.int64)

    # ------------------------------------------------------------------ observe / act
    def observe(self, level: str) -> list[Turn]:
        turns = [t for a in self.agents[level] if (t := a.observe()) is not None]
        self.turns[level] = {t.agent: t for t in turns}
        return turns

    def act(self, level: str, actions: dict) -> None:
        """Apply the level's choices, one per deciding agent (None for a null turn); every action
        must be allowed by its turn's mask. The UA level's act steps the simulator."""
        turns = self.turns.get(level, {})
        if set(actions) != set(turns):
            raise ValueError(f"{level}: actions for agents {sorted(actions)}, deciding now are {sorted(turns)}")
        if turns:
            self.log.decided[level] = sorted(actions)
            self.log.actions[level] = actions
        agents = self.agents[level]
        for agent in sorted(actions):  # every action checked before any is applied
            agents[agent].check(actions[agent])
        for agent in sorted(actions):
            self._publish(agents[agent].act(actions[agent]))
        if level == "ua":
            self._step_sim()

    def _step_sim(self) -> None:
        published = self.host.step(self._commands)
        self.log.commands = self.host.last_commands
        self._rewards()
        self.done = self.host.done
        self.finished_log = self.log
        if self.done:  # the final world state (`done`) still reaches every agent
            self.log = StepLog(self.host.t)
            self._publish(published)
        else:
            self._begin_step(published)

    # ------------------------------------------------------------------ rewards and critic (centralised)
    def _ua_tasks(self) -> np.ndarray:
        return np.array([ua.task for ua in self.uas], np.int64)

    def _snapshot(self):
        return self.reward_model.start(self.sim, 0, self._ua_tasks())

    def _rewards(self) -> None:
        r_cca, r_ba, r_ua = self.reward_model.step(self.sim, 0, self._pre, self.cca.assigned, self._ua_tasks())
        self.rewards = {"cca": r_cca, "ba": r_ba, "ua": r_ua}

    def critic_input(self) -> np.ndarray:
        """The critic's input at this step (firefight/runtime/centralised.py): the true global state and
        the commands in force."""
        return critic_input(self.levels, self.caps, self.sim, 0, self.seed, self.tasks, self.cca.last_action,
                            [a.last_action for a in self.bas], [a.last_action for a in self.uas])
