"""The strong optimiser: a rolling-horizon routing plan solved by OR-Tools every minute; planned flight.

Every minute the required drops are routed afresh over the UAVs that are operational:

  - a visit is one drop on a hotspot; hotspot k needs ceil((I_k - I_safe) / (eta C_max)) of them
    (less what UAVs already flying to it will drop), at most `max_visits_per_hotspot` of them in
    one plan (it is re-solved every minute, and only each UAV's next sortie or two are flown before
    then), and skipping one costs what serving it at the
    end of the horizon would, plus its priority times `skip_penalty_j_per_priority` (the visits are
    optional, so an infeasible fleet still solves);
  - a UAV carries one load, so every leg to a drop after the first passes a water source: the arc
    between two visits goes through the usable source that makes it shortest (the reload), and a
    UAV's first leg goes direct if it has water aboard;
  - each UAV's route starts where and when its running macro-action ends and ends at its base; the
    route's whole flight must fit its fuel above the reserve (the simulator's sortie rule);
  - one UAV holds a hotspot at a time (from take-off at a source to its drop, the simulator's
    rule): consecutive drops on a hotspot are at least the longest such hold apart;
  - the objective is J's structure with the plan's own times: fuel (w_cost per tonne), the last
    drop's step (w_time, OR-Tools' global span) and each drop's step weighted by its share of the
    hotspot's intensity (w_fire, as J_fire would grow while it waits).

OR-Tools' routing solver (cheapest-arc first solution, then guided local search) runs for a fixed
number of solutions (`solver_solutions`), single-threaded, so a seed gives the same plan every
time; its wall time is in `decision_times`. Each UAV then flies its route as a task list with
`PlanExecutor`, whose choice of source on the way is the routing's reload rule.

`AssignmentPolicy` is the simpler optimiser it is compared with: a min-cost assignment every
minute (`scipy.optimize.linear_sum_assignment`) of UAVs to hotspots, one UAV per hotspot per
round, rounds until every UAV has a hotspot or no drop is left. Which of the two is registered as
`optimizer` is decided on calibration seeds (docs/assumptions.md, 'The optimiser').
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np
import yaml

from firefight.baselines import plan_cost as PC
from sim_node import core as C

CONFIG_PATH = Path(__file__).with_name("planners.yaml")
J_UNITS = 1_000_000  # OR-Tools costs are integers: micro-J


@dataclass(frozen=True)
class OptimizerConfig:
    name: str
    decision_steps: int
    solver_solutions: int
    solver_branches: int
    max_visits_per_hotspot: int
    skip_penalty_j_per_priority: float
    plan_horizon_min: float


def load_optimizer_config(name: str = "optimizer", path: Path = CONFIG_PATH, **override) -> OptimizerConfig:
    data = yaml.safe_load(Path(path).read_text())["optimizer"]
    known = {f.name for f in fields(OptimizerConfig)} - {"name"}
    values = {k: v for k, v in data.items() if k in known}
    if set(known) - set(values):
        raise ValueError(f"{path}: optimizer settings missing {sorted(set(known) - set(values))}")
    return replace(OptimizerConfig(name=name, **values), **override)


def required_drops(inst: PC.PlanInstance) -> np.ndarray:
    """Drops each active hotspot still needs at today's intensity, less those already on their way."""
    per_drop = inst.prm[PC.M_ETA] * inst.prm[PC.M_WATER_CAP]
    need = np.ceil((inst.hot_i - inst.prm[PC.M_I_SAFE]) / per_drop).astype(np.int64)
    for k in inst.uav_commit[inst.uav_commit >= 0]:
        need[k] -= 1
    return np.maximum(need, 0)


@dataclass
class Start:
    """Where, when and how a UAV's route begins: after its running macro-action (and, for a UAV
    flying to a hotspot, after that drop)."""
    point: int
    step: int
    fuel: float
    loaded: bool


def route_starts(inst: PC.PlanInstance) -> list[Start]:
    """Every UAV's start. One that can afford no hotspot still needing drops starts at its base,
    refuelled (landing refuels at once), when it could be there: the executor sends it home first,
    as it does any UAV whose task is beyond its fuel, and a route from where it is would be empty
    and leave it holding there with the fuel it has."""
    need = required_drops(inst)
    fpk, reserve = inst.prm[PC.M_FUEL_PER_KM], inst.prm[PC.M_RESERVE]
    out = []
    for i in range(len(inst.uav_ready)):
        if inst.uav_commit[i] >= 0:  # it drops first, then starts empty from the hotspot
            s = Start(int(inst.uav_point[i]), int(inst.uav_ready[i]) + 1, float(inst.uav_fuel[i]), False)
        else:
            s = Start(int(inst.uav_point[i]), int(inst.uav_ready[i]), float(inst.uav_fuel[i]),
                      bool(inst.uav_water[i] > 0))
        home = int(inst.uav_home[i])
        if s.point != home and need.any():
            cheapest = min(leg(inst, s.point, k, s.loaded)[0] + inst.dist[inst.hot_point[k], home]
                           for k in np.flatnonzero(need))
            if fpk * cheapest > s.fuel - reserve:
                s = Start(home, s.step + int(inst.steps[s.point, home]), float(inst.prm[PC.M_FUEL_CAP]), s.loaded)
        out.append(s)
    return out


def leg(inst: PC.PlanInstance, a: int, k: int, loaded: bool) -> tuple[float, int]:
    """(km, steps until the drop has happened) of a sortie from point a to hotspot k: direct if
    loaded, else through the best source on the way and a full scoop (at a source: scoop there)."""
    h = inst.hot_point[k]
    scoop = int(math.ceil(inst.prm[PC.M_WATER_CAP] / inst.prm[PC.M_SCOOP_PER_STEP]))
    if loaded:
        return inst.dist[a, h], int(inst.steps[a, h]) + 1
    if inst.is_source[a]:
        return inst.dist[a, h], scoop + int(inst.steps[a, h]) + 1
    s = inst.via[a, k]
    if s < 0:
        return math.inf, 1 << 30
    # the reload is at a holding slot on the source's ring: the executor's fuel check adds the ring's
    # diameter for it (the simulator's sortie rule), so the route's fuel does too; its steps are the
    # source point's (within a step of the slot's)
    ring = inst.prm[PC.M_SRC_RING2]
    return inst.dist[a, s] + ring + inst.dist[s, h], int(inst.steps[a, s]) + scoop + int(inst.steps[s, h]) + 1


class _RollingPolicy(PC.ReplanningPolicy):
    """Shared frame: plan every `decision_steps`, fly the plan with PlanExecutor in between."""

    flight_mode = "planned"

    def __init__(self, cfg: OptimizerConfig):
        self.cfg = cfg
        super().__init__(cfg.name, cfg.decision_steps)
        self.last_plan: dict[int, list[list[int]]] = {}

    def decide(self, sim: C.FireFightSim, b: int) -> None:
        inst = PC.plan_instance(sim, b, self.cfg.plan_horizon_min)
        tasks = self.plan(inst) if len(inst.hot_ids) else [[] for _ in range(sim.n_uav)]
        self.executor.set_plan(b, tasks)
        self.last_plan[b] = tasks

    def plan(self, inst: PC.PlanInstance) -> list[list[int]]:
        raise NotImplementedError


class RoutingPolicy(_RollingPolicy):
    """The OR-Tools rolling-horizon routing plan (module docstring)."""

    def __init__(self, cfg: OptimizerConfig):
        super().__init__(cfg)
        self.search_branches: list[int] = []  # per solve, beside decision_times (bench/bench_variants.py)

    def plan(self, inst: PC.PlanInstance) -> list[list[int]]:
        routes, _, _, branches = solve_routing(inst, self.cfg)
        self.search_branches.append(branches)
        return [[int(inst.hot_ids[k]) for k in r] for r in routes]


def solve_routing(inst: PC.PlanInstance, cfg: OptimizerConfig):
    """Routes (per UAV, hotspot model indices in order), the solver's objective (micro-J), the
    planned step of every drop (per UAV, in route order) and the search branches the solve took."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    prm = inst.prm
    n_uav = len(inst.uav_ready)
    vehicles = [i for i in range(n_uav) if inst.uav_ok[i]]
    starts = route_starts(inst)
    need = np.minimum(required_drops(inst), cfg.max_visits_per_hotspot)
    fpk, reserve = prm[PC.M_FUEL_PER_KM], prm[PC.M_RESERVE]
    for k in np.flatnonzero(need):  # a drop no UAV can afford is skipped anyway: leave it out of the model
        if not any(fpk * (leg(inst, starts[i].point, k, starts[i].loaded)[0]
                          + inst.dist[inst.hot_point[k], inst.uav_home[i]]) <= starts[i].fuel - reserve
                   for i in vehicles):
            need[k] = 0
    visit_hot = np.repeat(np.arange(len(need)), need)  # one visit per required drop
    n_v, n_d = len(vehicles), len(visit_hot)
    routes = [[] for _ in range(n_uav)]
    drop_steps = [[] for _ in range(n_uav)]
    if n_v == 0 or n_d == 0:
        return routes, 0, drop_steps, 0
    homes = sorted({int(inst.uav_home[i]) for i in vehicles})
    # nodes: one start per vehicle, one end per base, then the visits
    n_nodes = n_v + len(homes) + n_d
    end_node = {h: n_v + j for j, h in enumerate(homes)}
    visit0 = n_v + len(homes)
    big = 1 << 40
    metres = np.zeros((n_nodes, n_nodes), np.int64)
    steps = np.zeros((n_nodes, n_nodes), np.int64)

    def fill(node, point, loaded):
        for c, k in enumerate(visit_hot):
            km, st = leg(inst, point, k, loaded)
            metres[node, visit0 + c] = big if not math.isfinite(km) else round(km * 1000)
            steps[node, visit0 + c] = st
        for h, e in end_node.items():
            metres[node, e] = round(inst.dist[point, h] * 1000)  # the way home: fuel, not time
    for v, i in enumerate(vehicles):
        fill(v, starts[i].point, starts[i].loaded)
    for c, k in enumerate(visit_hot):
        fill(visit0 + c, inst.hot_point[k], False)

    manager = pywrapcp.RoutingIndexManager(n_nodes, n_v, list(range(n_v)),
                                           [end_node[int(inst.uav_home[i])] for i in vehicles])
    routing = pywrapcp.RoutingModel(manager)
    fuel_t_per_m = prm[PC.M_FUEL_PER_KM] / 1e6
    arc_cost = np.round(metres * fuel_t_per_m * prm[PC.M_W_COST] * J_UNITS).astype(np.int64)
    arc_cost[metres >= big] = big
    routing.SetArcCostEvaluatorOfAllVehicles(routing.RegisterTransitMatrix(arc_cost.tolist()))

    fuel_cb = routing.RegisterTransitMatrix(np.minimum(metres, big).tolist())
    usable = [max(0, int((starts[i].fuel - prm[PC.M_RESERVE]) / prm[PC.M_FUEL_PER_KM] * 1000)) for i in vehicles]
    routing.AddDimensionWithVehicleCapacity(fuel_cb, 0, usable, True, "fuel")

    horizon = int(prm[PC.M_HORIZON]) + max(s.step for s in starts) + 1
    time_cb = routing.RegisterTransitMatrix(np.minimum(steps, horizon).tolist())
    routing.AddDimension(time_cb, horizon, 4 * horizon, False, "time")
    clock = routing.GetDimensionOrDie("time")
    step_j = prm[PC.M_DT_MIN] * J_UNITS
    clock.SetGlobalSpanCostCoefficient(int(round(prm[PC.M_W_TIME] * step_j)))
    for v, i in enumerate(vehicles):
        clock.CumulVar(routing.Start(v)).SetValue(starts[i].step)
    for k in range(len(need)):
        copies = [manager.NodeToIndex(visit0 + c) for c in np.flatnonzero(visit_hot == k)]
        if not len(copies):
            continue
        per_step = max(1, int(round(prm[PC.M_W_FIRE] * step_j * inst.hot_i[k] / len(copies) / prm[PC.M_NORM])))
        # skipping a drop costs at least serving it at the end of the horizon, plus its priority
        skip = per_step * horizon + int(cfg.skip_penalty_j_per_priority * inst.hot_priority[k] * J_UNITS)
        for index in copies:
            clock.SetCumulVarSoftUpperBound(index, 0, per_step)
            routing.AddDisjunction([index], skip)
        if len(copies) > 1 and prm[PC.M_MAX_PER_HOT] <= 1:
            # one UAV holds a hotspot at a time, from take-off at a source to its drop: consecutive
            # drops are at least the longest such hold apart, whichever source each comes from
            hold = int(max(inst.steps[s, inst.hot_point[k]] for s in np.flatnonzero(inst.is_source))) + 1
            for a, b in zip(copies, copies[1:]):
                routing.solver().Add(clock.CumulVar(b) >= clock.CumulVar(a) + hold)

    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    params.solution_limit = cfg.solver_solutions
    # guided local search stops at its solution limit only if it keeps finding solutions; where the
    # model admits few (every visit but one unaffordable, say) it searches on for ever. A limit on
    # search branches bounds it and, unlike a time limit, gives the same plan on every machine.
    routing.AddSearchMonitor(routing.solver().BranchesLimit(cfg.solver_branches))
    solution = routing.SolveWithParameters(params)
    branches = routing.solver().Branches()
    if solution is None:
        return routes, None, drop_steps, branches
    for v, i in enumerate(vehicles):
        index = routing.Start(v)
        while not routing.IsEnd(index):
            node = manager.IndexToNode(index)
            if node >= visit0:
                routes[i].append(int(visit_hot[node - visit0]))
                drop_steps[i].append(solution.Value(clock.CumulVar(index)))
            index = solution.Value(routing.NextVar(index))
    return routes, solution.ObjectiveValue(), drop_steps, branches


class AssignmentPolicy(_RollingPolicy):
    """A min-cost assignment every minute (module docstring). A UAV's cost for hotspot k is
    I_k x (its drop step - the latest drop step of the round), so the assignment serves the hottest
    hotspots first and each by a UAV that reaches it soon."""

    def plan(self, inst: PC.PlanInstance) -> list[list[int]]:
        from scipy.optimize import linear_sum_assignment
        n_uav = len(inst.uav_ready)
        starts = route_starts(inst)
        need = required_drops(inst)
        free = [i for i in range(n_uav) if inst.uav_ok[i] and inst.uav_commit[i] < 0]
        tasks = [[] for _ in range(n_uav)]
        usable = {i: starts[i].fuel - inst.prm[PC.M_RESERVE] for i in free}
        fpk = inst.prm[PC.M_FUEL_PER_KM]
        left = need.copy()
        while free and left.sum() > 0:
            hot = np.flatnonzero(left > 0)
            eta = np.full((len(free), len(hot)), np.inf)
            for r, i in enumerate(free):
                s = starts[i]
                for c, k in enumerate(hot):
                    km, st = leg(inst, s.point, k, s.loaded)
                    if fpk * (km + inst.dist[inst.hot_point[k], inst.uav_home[i]]) <= usable[i]:
                        eta[r, c] = s.step + st
            if not np.isfinite(eta).any():
                break
            latest = eta[np.isfinite(eta)].max() + 1
            cost = np.where(np.isfinite(eta), inst.hot_i[hot][None] * (eta - latest), 0.0)
            rows, cols = linear_sum_assignment(cost)
            chosen = [(r, c) for r, c in zip(rows, cols) if np.isfinite(eta[r, c])]
            if not chosen:
                break
            for r, c in chosen:
                tasks[free[r]].append(int(inst.hot_ids[hot[c]]))
                left[hot[c]] -= 1
            taken = {r for r, _ in chosen}
            free = [i for r, i in enumerate(free) if r not in taken]
        return tasks
