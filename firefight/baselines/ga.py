"""GA (paper §5.3): a genetic algorithm over task plans, rerun every minute; direct flight.

The chromosome is N x L integers (L = 10): row i is UAV i's task list, a gene is a hotspot (1..K
over the hotspots active now; 0 = no task). Each minute the GA starts from a random population
and runs a fixed number of generations:

    evaluate every plan (fitness = -J of the plan, from `firefight/baselines/plan_cost.py`, the whole
      population in one compiled call)
    repeat `generations` times:
      the `elites` best plans survive unchanged (our assumption; the text is silent)
      fill the rest in pairs: two parents by tournament (the best of `tournament` drawn at random),
        single-point crossover with probability `crossover_prob` (one cut in the flattened N x L
        chromosome, tails swapped), then each gene mutates with probability `mutation_prob` to a
        random hotspot or 0
      evaluate the new plans

The generation loop is the Python below (`run_ga`); breeding and the population's evaluation
are compiled kernels. The best plan found is flown by `PlanExecutor` until the next minute. Every number above lives in
`firefight/baselines/planners.yaml`. The GA's random numbers come from its own SplitMix64 stream, seeded by
the episode seed and the step, so a seed gives the same episode alone or in a batch, and no draw
of the simulator's own streams depends on it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np
import yaml
from numba import njit, uint64

from firefight.baselines import plan_cost as PC
from sim_node import core as C

CONFIG_PATH = Path(__file__).with_name("planners.yaml")
STREAM_GA = 6  # after the simulator's streams (sim_node/rng.py)


@dataclass(frozen=True)
class GAConfig:
    name: str
    genes_per_uav: int
    population: int
    tournament: int
    crossover_prob: float
    mutation_prob: float
    generations: int
    elites: int
    decision_steps: int
    plan_horizon_min: float
    warm_start: bool


def load_ga_config(name: str = "ga", path: Path = CONFIG_PATH, **override) -> GAConfig:
    """`ga` (the paper's settings), or `ga_reduced` (the same with its own lines overriding)."""
    data = yaml.safe_load(Path(path).read_text())
    values = dict(data["ga"])
    if name != "ga":
        values.update(data[name])
    known = {f.name for f in fields(GAConfig)} - {"name"}
    unknown = set(values) - known
    if unknown:
        raise ValueError(f"{path}: unknown GA settings {sorted(unknown)}")
    return replace(GAConfig(name=name, **values), **override)


# ------------------------------------------------------------------ the GA's random numbers
# Kept in this file: a cached numba kernel is recompiled only when its own file changes, so a kernel
# here must not call one compiled in another module (it would keep running the old code).
_GOLDEN = uint64(0x9E3779B97F4A7C15)
_M1 = uint64(0xBF58476D1CE4E5B9)
_M2 = uint64(0x94D049BB133111EB)


@njit(cache=True)
def _mix(z):
    z = (z ^ (z >> uint64(30))) * _M1
    z = (z ^ (z >> uint64(27))) * _M2
    return z ^ (z >> uint64(31))


@njit(cache=True)
def ga_state(seed, step):
    """The GA's SplitMix64 generator for one decision of one episode: keys hashed as
    `sim_node.rng` hashes them, on a stream of its own."""
    state = np.zeros(1, np.uint64)
    h = _mix(uint64(seed) + _GOLDEN)
    h = _mix(h ^ (uint64(STREAM_GA) * _GOLDEN))
    state[0] = _mix(h ^ (uint64(step) + _GOLDEN * uint64(3)))
    return state


@njit(cache=True)
def _next(state):
    state[0] += _GOLDEN
    return _mix(state[0])


@njit(cache=True)
def _uniform(state):
    return (_next(state) >> uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def _below(state, n):
    return min(n - 1, int(_uniform(state) * n))


# ------------------------------------------------------------------ operators
@njit(cache=True)
def random_population(state, n_plans, n_genes, k):
    pop = np.empty((n_plans, n_genes), np.int64)
    for q in range(n_plans):
        for g in range(n_genes):
            pop[q, g] = _below(state, k + 1)
    return pop


@njit(cache=True)
def _tournament(state, cost_j, size):
    best = _below(state, cost_j.shape[0])
    for _ in range(size - 1):
        q = _below(state, cost_j.shape[0])
        if cost_j[q] < cost_j[best]:
            best = q
    return best


@njit(cache=True)
def _mutate(state, child, k, p_mut):
    """Each gene with probability p_mut becomes a random value in 0..k. The gap to the next
    mutated gene is drawn geometrically: the same distribution as one draw per gene, fewer draws."""
    log_keep = math.log(1.0 - p_mut)
    g = int(math.log(1.0 - _uniform(state)) / log_keep)
    while g < child.shape[0]:
        child[g] = _below(state, k + 1)
        g += 1 + int(math.log(1.0 - _uniform(state)) / log_keep)


@njit(cache=True)
def breed(pop, cost_j, state, k, tournament, p_cross, p_mut, elites, nxt, elite_rows):
    """The next generation into `nxt`: the `elites` best plans unchanged (their rows in `pop` go
    to `elite_rows`), then children in pairs: tournament parents, single-point crossover, mutation."""
    n_plans, n_genes = pop.shape
    order = np.argsort(cost_j, kind="mergesort")
    for e in range(elites):
        elite_rows[e] = order[e]
        nxt[e] = pop[order[e]]
    c = elites
    while c < n_plans:
        a = _tournament(state, cost_j, tournament)
        b = _tournament(state, cost_j, tournament)
        pair = 2 if c + 1 < n_plans else 1
        nxt[c] = pop[a]
        if pair == 2:
            nxt[c + 1] = pop[b]
        if _uniform(state) < p_cross:
            cut = 1 + _below(state, n_genes - 1)
            for g in range(cut, n_genes):
                if pair == 2:
                    nxt[c, g], nxt[c + 1, g] = pop[b, g], pop[a, g]
                else:
                    nxt[c, g] = pop[b, g]
        for child in range(c, c + pair):
            _mutate(state, nxt[child], k, p_mut)
        c += pair


@dataclass
class GARun:
    """One minute's GA run: its instance, final population and costs, and the best plan."""
    instance: PC.PlanInstance
    population: np.ndarray   # (P, N * L)
    costs: np.ndarray        # (P, 4): time (min), fire, fuel (t), J over the horizon
    best: np.ndarray         # (N, L) genes of the best plan
    best_j: np.ndarray       # (generations + 1,) best J so far, per generation
    seconds: float


def run_ga(inst: PC.PlanInstance, cfg: GAConfig, state: np.ndarray, warm: np.ndarray | None = None) -> GARun:
    """The GA on one instance (at least one active hotspot). `warm` (N, L), if given, replaces the
    first random plan."""
    t0 = time.perf_counter()
    n, L, k = len(inst.uav_ready), cfg.genes_per_uav, len(inst.hot_ids)
    pop = random_population(state, cfg.population, n * L, k)
    if warm is not None:
        pop[0] = warm.ravel()
    model = PC._args(inst)
    costs = np.zeros((cfg.population, 4))
    PC.evaluate_population(pop, L, *model, costs)
    nxt, nxt_costs = np.empty_like(pop), np.empty_like(costs)
    elite_rows = np.zeros(cfg.elites, np.int64)
    best_j = np.zeros(cfg.generations + 1)
    best_j[0] = costs[:, PC.R_J].min()
    for gen in range(cfg.generations):
        breed(pop, costs[:, PC.R_J], state, k, cfg.tournament, cfg.crossover_prob, cfg.mutation_prob,
              cfg.elites, nxt, elite_rows)
        nxt_costs[:cfg.elites] = costs[elite_rows]
        PC.evaluate_population(nxt[cfg.elites:], L, *model, nxt_costs[cfg.elites:])
        pop, nxt, costs, nxt_costs = nxt, pop, nxt_costs, costs
        best_j[gen + 1] = costs[:, PC.R_J].min()
    best = pop[int(np.argmin(costs[:, PC.R_J]))].reshape(n, L).copy()
    return GARun(inst, pop, costs, best, best_j, time.perf_counter() - t0)


def tasks_of(genes: np.ndarray, hot_ids: np.ndarray) -> list[list[int]]:
    """Each UAV's task list (simulator hotspot indices) from a plan's genes (N, L)."""
    return [[int(hot_ids[g - 1]) for g in row if g > 0] for row in genes]


def genes_of(tasks: list[list[int]], hot_ids: np.ndarray, L: int) -> np.ndarray:
    """A plan's genes (N, L) from task lists, keeping the tasks whose hotspots are in `hot_ids`."""
    index = {int(h): g + 1 for g, h in enumerate(hot_ids)}
    genes = np.zeros((len(tasks), L), np.int64)
    for i, row in enumerate(tasks):
        kept = [index[h] for h in row if h in index][:L]
        genes[i, :len(kept)] = kept
    return genes


class GAPolicy(PC.ReplanningPolicy):
    """The GA as a sim-level policy: `policy(sim) -> commands (B, N, 2)`, state per environment."""

    flight_mode = "direct"  # the paper's GA has no path planner

    def __init__(self, config: GAConfig | None = None):
        self.cfg = config or load_ga_config("ga")
        super().__init__(self.cfg.name, self.cfg.decision_steps)
        self.last_run: dict[int, GARun] = {}

    def new_episode(self, b: int) -> None:
        self.last_run.pop(b, None)

    def decide(self, sim: C.FireFightSim, b: int) -> None:
        inst = PC.plan_instance(sim, b, self.cfg.plan_horizon_min)
        if len(inst.hot_ids) == 0:
            self.executor.set_plan(b, [[] for _ in range(sim.n_uav)])
            return
        warm = None
        if self.cfg.warm_start and b in self.executor.tasks:
            warm = genes_of(self.executor.tasks[b], inst.hot_ids, self.cfg.genes_per_uav)
        run = run_ga(inst, self.cfg, ga_state(int(sim.ei[b, C.SEED]), inst.start_t), warm)
        self.last_run[b] = run
        self.executor.set_plan(b, tasks_of(run.best, inst.hot_ids))


# ------------------------------------------------------------------ the model against the simulator
def final_population_errors(sc, seed: int, at: int, cfg: GAConfig, n_plans: int, realisations: int) -> list[dict]:
    """The plan-cost model against the simulator, on the best `n_plans` distinct plans of the GA's
    final population at step `at` of a GA episode on `seed`. Each plan is flown open-loop (no
    replanning) from that state once per spread realisation (the same state under episode seeds
    seed + 1000 r, which redraw only the per-step spread numbers); the model's components are
    compared with their mean. Rows: seed, at, model, sim, rel_err (time, fire, fuel)."""
    from sim_node.layout import sample_layout
    lay = sample_layout(sc, seed)
    sim = C.FireFightSim(sc, 1, GAPolicy.flight_mode)
    sim.load_layout(0, seed, lay)
    policy = GAPolicy(cfg)
    while sim.ei[0, C.T] < at and not sim.done[0]:
        sim.step(policy(sim))
    inst = PC.plan_instance(sim, 0, cfg.plan_horizon_min)
    if sim.done[0] or len(inst.hot_ids) == 0:
        return []
    run = run_ga(inst, cfg, ga_state(seed, at))
    _, first = np.unique(run.population, axis=0, return_index=True)
    rows = []
    for q in sorted(first, key=lambda q: run.costs[q, PC.R_J])[:n_plans]:
        tasks = tasks_of(run.population[q].reshape(sim.n_uav, -1), inst.hot_ids)
        flown = []
        for r in range(realisations):
            other = C.FireFightSim(sc, 1, GAPolicy.flight_mode)
            other.load_layout(0, seed, lay)
            for name in ("uf", "ui", "hf", "hi", "sf", "ef", "ei", "wp", "ring_inc", "ring_agg", "so", "sof",
                         "refusals"):
                getattr(other, name)[:] = getattr(sim, name)
            other.ei[0, C.SEED] = seed + 1000 * r
            flown.append(PC.fly_plan(other, 0, tasks, cfg.plan_horizon_min))
        real = np.mean(flown, axis=0)[:3]
        model = run.costs[q, :3]
        rows.append({"seed": seed, "at": at, "model": model.tolist(), "sim": real.tolist(),
                     "rel_err": ((model - real) / real).tolist()})
    return rows
