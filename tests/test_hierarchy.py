"""The hierarchical runner: decision schedule, commands in force, rewards, reporting, determinism,
traces and diff, and the flat PettingZoo environment."""

import json

import msgspec
import numpy as np
import pytest

from firefight.cli import main
from firefight_msgs_json import BaSummary, BaTask, CcaAssignment
from firefight.levels.config import load_levels
from firefight.runtime.env import HierarchicalEnv
from firefight.runtime.runner import random_masked, run_hierarchy, scripted
from sim_node import core as C
from sim_node.scenario import load_scenario
from simkit import hierarchy_step, layout, run_steps, tiny


def _env_on(sc, lay, levels=None):
    env = HierarchicalEnv(sc, levels)
    orig = env.sim.reset
    env.sim.reset = lambda seeds: env.sim.load_layout(0, seeds[0], lay)
    return env, orig


@pytest.mark.parametrize("arrival, cca_extra, ba_extra", [(7, [7], [7]), (8, [8], [9])])
def test_event_schedule(tmp_path, arrival, cca_extra, ba_extra):
    """A hotspot above 3000 appears at `arrival`: the CCA decides at once, the BAs at that step and
    10 s later; both then keep their 60 s / 20 s rhythm."""
    sc = tiny(tmp_path, n_hot=2, time={"step_limit_min": 3})
    lay = layout(sc, [[0, 0]], [[30, 0]], [[60, 60], [61, 60]], [3000.0, 3500.0], appear=[0, arrival])
    env, _ = _env_on(sc, lay)
    decided = {"cca": [], "ba": []}
    for level, turns in run_steps(env, scripted(env.caps), 0, 18):
        if level in decided and turns:
            decided[level].append(env.t)
    regular_cca = [0, 6, 12]
    regular_ba = list(range(0, 18, 2))
    assert decided["cca"] == sorted(set(regular_cca + cca_extra))
    assert decided["ba"] == sorted(set(regular_ba + [arrival] + ba_extra))


def test_last_command_stays_in_force_and_is_repeated_complete():
    env = HierarchicalEnv(load_scenario("static"))
    method = scripted(env.caps)
    env.use(method.policies, method.greedy)
    env.reset(0)
    prev_assigned = None
    for _ in range(30):
        for level, turns in hierarchy_step(env):
            pass
        log = env.finished_log
        assignments = [m for m in log.messages if isinstance(m, CcaAssignment)]
        tasks = [m for m in log.messages if isinstance(m, BaTask)]
        if log.step % 6 == 0:
            assert len(assignments) == 1
            a = assignments[0]
            assert sorted(a.hotspot_id) == sorted(np.flatnonzero(env.assigned >= 0).tolist())  # complete
        else:
            assert assignments == []
            assert np.array_equal(env.assigned, prev_assigned)  # unchanged between decisions
        if log.step % 2 == 0:
            assert sorted(m.uav for m in tasks) == list(range(10))  # every UAV hears its task
            assert [m.hotspot for m in sorted(tasks, key=lambda m: m.uav)] == env.tasks.tolist()  # complete
        else:
            assert tasks == []
        prev_assigned = env.assigned.copy()


def test_base_without_a_feasible_uav_reports_and_the_cca_reassigns(tmp_path):
    sc = tiny(tmp_path, n_uav=2, n_hot=2, uav={"per_base": [1, 1]}, time={"step_limit_min": 5})
    lay = layout(sc, [[0, 0], [40, 0]], [[20, 10]], [[5, 20], [35, 20]], [3000.0, 3000.0])
    env, _ = _env_on(sc, lay)
    method = scripted(env.caps)
    env.use(method.policies, method.greedy)
    env.reset(0)
    for _ in range(2):
        list(hierarchy_step(env))
    assert set(env.assigned[:2]) == {0, 1}  # one hotspot each
    env.sim.ui[0, 0, C.FAILED] = 1  # base 0's only UAV fails on the ground (repair pending)
    env.sim.ui[0, 0, C.TASK], env.sim.ui[0, 0, C.DONE], env.sim.ui[0, 0, C.REPAIR_LEFT] = C.RETURN, 1, 999
    summaries = []
    for _ in range(12):
        list(hierarchy_step(env))
        summaries += [m for m in env.finished_log.messages if isinstance(m, BaSummary) and m.base == 0]
    assert any(m.unserved_hotspots or m.available == 0 for m in summaries)
    assert summaries[-1].failed == 1 and summaries[-1].available == 0
    assert (env.assigned[:2] == 1).all()  # the CCA moved base 0's hotspot to base 1


def test_uav_reward_terms():
    cfg = load_levels().rewards.ua
    s = cfg.scale
    from uav_node.ua import reward
    base = dict(drop_on_task=False, scooped=False, fuel_kg=0.0, airborne=False, dt_s=10.0,
                low_fuel=False, nofly_entries=0, progress_km=0.0)
    assert reward(cfg, **{**base, "drop_on_task": True}) == pytest.approx(100 * s)
    assert reward(cfg, **{**base, "scooped": True}) == pytest.approx(20 * s)
    assert reward(cfg, **{**base, "airborne": True, "fuel_kg": 8.0}) == pytest.approx((-0.008 - 0.1) * s)
    assert reward(cfg, **{**base, "low_fuel": True}) == pytest.approx(-50 * s)
    assert reward(cfg, **{**base, "low_fuel": True, "nofly_entries": 2}) == pytest.approx(-1000 * s)  # larger only
    assert reward(cfg, **{**base, "progress_km": 1.5}) == pytest.approx(1.5 * s)


def test_progress_reward_cannot_be_farmed(tmp_path):
    """With only the progress term on, each step's UA reward is the distance it closed on an
    unchanged task, derived here from the trace alone (positions from the world states, tasks from
    the UAV status messages): a potential difference, so flying away costs what flying back earns."""
    levels = load_levels()
    zero = msgspec.structs.replace(levels.rewards.ua, drop=0, scoop=0, fuel_per_kg=0, time_per_s=0,
                                   low_fuel=0, nofly=0, progress_per_km=1.0, scale=1.0)
    levels = msgspec.structs.replace(levels, rewards=msgspec.structs.replace(levels.rewards, ua=zero))
    env = HierarchicalEnv(load_scenario("static"), levels)
    trace = tmp_path / "t.jsonl"
    run_hierarchy(env, scripted(env.caps), 3, trace=trace)
    steps = [json.loads(line) for line in trace.read_text().splitlines()]

    def of(step, schema):
        return [m for m in step["messages"] if m["schema"] == schema]

    def dist(world, i, k):
        j = world["hotspot_id"].index(k)
        return np.hypot(world["hotspot_x"][j] - world["uav_x"][i], world["hotspot_y"][j] - world["uav_y"][i])

    task = [-1] * env.n_uav  # the task in force at the start of a step
    total, bound, moved = 0.0, 0.0, 0
    for step, after in zip(steps, steps[1:]):
        world, world_after = of(step, "firefight/world_state")[0], of(after, "firefight/world_state")[0]
        new = {m["uav"]: m["hotspot"] for m in of(step, "firefight/uav_status")}
        for i in range(env.n_uav):
            k = new[i]
            expected = dist(world, i, k) - dist(world_after, i, k) if k >= 0 and k == task[i] else 0.0
            assert step["rewards"]["ua"][i] == pytest.approx(expected, abs=1e-9), (step["step"], i)
            if k >= 0 and k != task[i]:
                bound += dist(world_after, i, k)  # a new task starts from zero: at most its distance
            total += expected
            moved += expected != 0.0
            task[i] = k
    assert moved > 100 and 0 < total <= bound


def test_ba_and_cca_rewards_follow_the_paper():
    from base_node.ba import reward as ba_reward
    from command_center_node.cca import reward as cca_reward
    cfg = load_levels().rewards
    r = cca_reward(cfg.cca, total_intensity=20000.0, initial_intensity=25000.0, dt_s=10.0, imbalance_value=0.2)
    assert r == pytest.approx(-(1.0 * 0.8 + 0.1 * 10 / 60 + 0.5 * 0.2))
    assert ba_reward(cfg.ba, r_cca=-1.0, intensity_drop=2400.0, idle_uavs=2) == pytest.approx(
        0.4 * -1.0 + 0.6 * (0.5 * 1.0 - 0.2 * 2))
    a5 = msgspec.structs.replace(cfg.ba, alpha=0.0)
    assert ba_reward(a5, r_cca=-1.0, intensity_drop=0.0, idle_uavs=0) == 0.0


def test_same_seed_same_episode_and_random_drops_water():
    env = HierarchicalEnv(load_scenario("static"))
    for make in (scripted, random_masked):
        a = run_hierarchy(env, make(env.caps), 4).metrics
        b = run_hierarchy(env, make(env.caps), 4).metrics
        c = run_hierarchy(env, make(env.caps), 5).metrics
        assert a == b and a["trajectory_sha256"] != c["trajectory_sha256"]
    drops = [run_hierarchy(env, random_masked(env.caps), s).metrics["drops"] for s in range(6)]
    assert sum(d > 0 for d in drops) >= 5  # masked random policies drop water in most episodes
    done = [run_hierarchy(env, scripted(env.caps), s).metrics for s in range(6)]
    assert sum(not m["timed_out"] for m in done) >= 3


def test_trace_records_every_message_and_diff_finds_a_planted_divergence(tmp_path):
    a, b, c = (tmp_path / f"{n}.jsonl" for n in "abc")
    assert main(["sim", "--method", "scripted", "--seed", "2", "--trace", str(a)]) == 0
    lines = a.read_text().splitlines()
    first = json.loads(lines[0])
    schemas = {m["schema"] for m in first["messages"]}
    assert {"firefight/episode_layout", "firefight/world_state", "firefight/cca_assignment",
            "firefight/ba_task", "firefight/uav_command", "firefight/uav_status"} <= schemas
    # transport fields differ, nothing else: identical
    rec = [json.loads(x) for x in lines]
    for r in rec:
        for m in r["messages"]:
            m["boot_id"] += 7
            m["seq"] += 1000
            m["sender"] += "-restarted"
    b.write_text("\n".join(json.dumps(r) for r in rec) + "\n")
    assert main(["diff", str(a), str(b)]) == 0
    # one field changed at step 40
    assert rec[40]["messages"][0]["schema"] == "firefight/world_state"
    rec[40]["messages"][0]["uav_x"][3] += 1e-9
    c.write_text("\n".join(json.dumps(r) for r in rec) + "\n")
    from sim_node.tracediff import first_divergence
    found = first_divergence(a, c)
    assert (found.step, found.field) == (40, "messages[0].uav_x[3]")
    assert main(["diff", str(a), str(c)]) == 1


def test_sim_cli_runs_the_hierarchy_methods(tmp_path):
    for method in ("scripted", "random"):
        out = tmp_path / f"{method}.json"
        assert main(["sim", "--method", method, "--suite", "dynamic-low", "--seed", "1", "--json", str(out)]) == 0
        m = json.loads(out.read_text())
        assert m["method"] == method and m["refused_commands"] == 0


def test_flat_env_passes_the_pettingzoo_parallel_api_test():
    from pettingzoo.test import parallel_api_test
    from firefight.runtime.flat_env import FlatUavEnv
    env = FlatUavEnv("static")
    parallel_api_test(env, num_cycles=200)
    obs, _ = env.reset(seed=3)
    o = obs["uav_0"]
    assert o["observation"].shape == (84,) and o["action_mask"].shape == (13,)
    assert env.split_action(env.joint_action(2, 4)) == (2, 4)
    assert env.split_action(env.joint_action(0, 1)) == (0, 1)


def test_joint_log_probability_sums_the_applicable_heads():
    from firefight.runtime.env import Turn
    from firefight.levels.agent import select
    caps = load_levels().capacities
    logits = np.log(np.array([0.5, 0.25, 0.25, 0, 0, 0.6, 0.4, 0, 0, 0], float) + 1e-300)
    mask = np.array([1, 1, 1, 0, 0, 1, 1, 0, 0, 0], bool)
    ua = Turn("ua", 0, np.zeros(29, np.float32), mask, False)
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(200):
        (macro, src), logp = select(ua, logits, caps, rng)
        seen.add(macro)
        if macro == 0:  # goto_water: macro head + source head
            assert logp == pytest.approx(np.log(0.5) + np.log([0.6, 0.4][src]))
        else:  # any other macro: the source head does not apply
            assert logp == pytest.approx(np.log(0.25))
    assert seen == {0, 1, 2}
    K, M = caps.hotspots, caps.bases
    cmask = np.zeros((K, M), bool)
    cmask[:2] = True  # two valid hotspot slots
    cca = Turn("cca", 0, np.zeros(165, np.float32), cmask.reshape(-1), False)
    action, logp = select(cca, np.zeros(K * M), caps, rng)
    assert (action[2:] == -1).all() and logp == pytest.approx(2 * np.log(1 / 3))
    assert select(Turn("ba", 0, np.zeros(78, np.float32), np.zeros(14, bool), True), np.zeros(14), caps, rng) == (None, 0.0)
