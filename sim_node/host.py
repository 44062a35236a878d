"""The simulator side of the message boundary: owns one FireFightSim environment, publishes the
layout, the world state and events, and steps from the UavCommand messages it receives.

    host = SimulatorHost(scenario)
    out = host.reset(seed)            # [EpisodeLayout, WorldState(0)]
    out = host.step(commands)         # UavCommands of step t -> [WorldState(t+1), Event?]

A UAV whose command did not arrive keeps its last command in force (the simulator continues its
running macro-action), and the miss is counted; so is a command that does not belong to this step
(wrong episode, step or UAV id, or a second one from the same UAV). The ROS simulator node
(node.py, with sim_node/lockstep.py) wraps this class and applies the same rule at its lockstep timeout.
"""

from __future__ import annotations

from firefight_msgs_json import Event, Outbox, UavCommand
from sim_node import core as C
from sim_node.scenario import Scenario
from sim_node.view import layout_message, world_message


class SimulatorHost:
    def __init__(self, scenario: Scenario, flight_mode: str = "planned", boot_id: int = 1):
        self.scenario = scenario
        self.sim = C.FireFightSim(scenario, 1, flight_mode)
        self.outbox = Outbox("sim", boot_id)
        self.missed = 0      # UAV commands that did not arrive for their step
        self.rejected = 0    # commands for another episode, step or UAV, or repeated
        self.layout = None

    @property
    def t(self) -> int:
        return int(self.sim.ei[0, C.T])

    @property
    def done(self) -> bool:
        return bool(self.sim.done[0])

    def reset(self, seed: int) -> list:
        self.sim.reset([seed])
        self.missed = self.rejected = 0
        self.layout = layout_message(self.sim, 0, self.outbox)
        return [self.layout] + self._publish()

    def _publish(self) -> list:
        world = world_message(self.sim, 0, self.outbox)
        self.world = world
        out = [world]
        if world.events:
            out.append(self.outbox.make(Event, world.step, episode_id=world.episode_id, causes=list(world.events)))
        return out

    def commands(self, msgs: list[UavCommand]):
        """The (N, 2) command array of this step from the messages that arrived."""
        cmd = self.sim.idle_commands()
        seen = set()
        for m in msgs:
            if (m.episode_id != self.layout.episode_id or m.step != self.t or not 0 <= m.uav < self.sim.n_uav
                    or m.uav in seen):
                self.rejected += 1
                continue
            seen.add(m.uav)
            cmd[0, m.uav] = (m.kind, m.target)
        self.missed += self.sim.n_uav - len(seen)
        return cmd

    def step(self, msgs: list[UavCommand]) -> list:
        """Advance one step with this step's commands; the new world state says `done` at the end."""
        self.last_commands = self.commands(msgs)
        self.sim.step(self.last_commands)
        return self._publish()
