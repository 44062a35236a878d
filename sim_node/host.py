"""The simulator side of the message boundary: owns one FireFightSim environment, publishes the
layout, the world state and events, and steps from the UavCommand messages it receives.

    host = SimulatorHost(scenario)
    out = host.reset(seed)            # [EpisodeLayout, WorldState(0)]
    out = host.step(commands)         # UavCommands of step t -> [WorldState(t+1), Event?]
    host.inject(item)                 # an injection (sim_node/injections.py) during the episode
    ok, why = host.request("fire", {"x_km": 40, ...})   # a service request: checked, never raises

Injections given at construction are applied in every episode: a fire appears and a failure
strikes at its `at_step`, before that step's world state is published; a link is cut or restored
from that step's messages on: the world state names the links cut (`links_cut`), and the receivers'
transport drops what they carry (the bus, firefight/runtime/env.py; the nodes, firefight/runtime/links.py).

A UAV whose command did not arrive keeps its last command in force (the simulator continues its
running macro-action), and the miss is counted; so is a command that does not belong to this step
(wrong episode, step or UAV id, or a second one from the same UAV). The ROS simulator node
(node.py, with sim_node/lockstep.py) wraps this class and applies the same rule at its lockstep timeout.
"""

from __future__ import annotations

from firefight_msgs_json import Event, Outbox, UavCommand
from sim_node import core as C
from sim_node.injections import Failure, Fire, InjectionError, Schedule, convert, repair_steps
from sim_node.scenario import SUITES, ScenarioError, load_scenario
from sim_node.scenario import Scenario
from sim_node.view import layout_message, world_message


class SimulatorHost:
    def __init__(self, scenario: Scenario, flight_mode: str = "planned", boot_id: int = 1, injections=()):
        self.scenario = scenario
        self.injections = list(injections)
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
        self.schedule = Schedule(self.scenario, self.injections)
        self.schedule.begin(self.sim)
        self.missed = self.rejected = 0
        self.layout = layout_message(self.sim, 0, self.outbox)
        return [self.layout] + self._publish()

    def _publish(self) -> list:
        self.links_cut = self.schedule.cut_links(self.t)
        world = world_message(self.sim, 0, self.outbox, self.links_cut)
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
        self.schedule.after_step(self.sim)
        return self._publish()

    def inject(self, item):
        """One injection during the episode (at_step None: the next step); returns it as scheduled,
        or raises InjectionError with the reason (the episode is unchanged then). It stays in
        `injections`, so a reset to the same seed replays it."""
        item = self.schedule.add(item, self.sim)
        self.injections.append(item)
        return item

    def request(self, kind: str, fields: dict) -> tuple[bool, str]:
        """A request to inject (`kind` fire, failure or link; `fields` as in an injections file,
        at_step optional): (accepted, message). Bad input is refused with the reason and changes
        nothing."""
        try:
            item = self.inject(convert(kind, fields, self.scenario, "request"))
        except InjectionError as e:
            return False, str(e)
        if isinstance(item, Fire):
            k = self.schedule.log[-1]["hotspot"]
            return True, (f"fire as hotspot {k} at step {item.at_step}: ({item.x_km:g}, {item.y_km:g}) km, "
                          f"intensity {item.intensity:g}, priority {item.priority}")
        if isinstance(item, Failure):
            return True, (f"uav_{item.uav} fails at step {item.at_step}, repaired "
                          f"{repair_steps(self.scenario, item)} steps after landing")
        return True, f"{item.action} base {item.base} - {item.peer} at step {item.at_step}"

    def reset_refusal(self, suite: str) -> str | None:
        """Why a reset to `suite` ("" = the running scenario) cannot be done on agents started on
        this scenario, or None: every agent's observation capacities and hotspot identities are
        its scenario's, so only the same scenario (any seed) fits."""
        if not suite:
            return None
        if suite not in SUITES:
            return f"field `suite` is {suite!r}, expected one of {', '.join(SUITES)}"
        try:
            other = load_scenario(suite)
        except ScenarioError as e:
            return str(e)
        sc = self.scenario
        if (other.n_bases, other.n_uavs) != (sc.n_bases, sc.n_uavs):
            return (f"suite {suite!r} has {other.n_bases} bases and {other.n_uavs} UAVs, the running graph "
                    f"{sc.n_bases} and {sc.n_uavs}")
        if other != sc:
            return (f"the agents run scenario {sc.name!r}; suite {suite!r} has the same counts but other "
                    f"capacities or rules: relaunch the graph with it")
        return None
