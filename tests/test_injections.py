"""Injected events (sim_node/injections.py): the file's checks, a fire and a failure in the
simulator core and in the hierarchy (event-driven replanning, reassignment), link cuts on the bus,
determinism, and `firefight sim/eval --inject`."""

import json

import numpy as np
import pytest
import yaml

from firefight.cli import main
from firefight_msgs_json import BaTask, CcaAssignment
from firefight.runtime.env import LEVELS, HierarchicalEnv
from firefight.runtime.runner import run_hierarchy, scripted
from sim_node import core as C
from sim_node.episode import state_bytes
from sim_node.injections import InjectionError, load_injections, parse_injections
from sim_node.scenario import load_scenario
from simkit import layout, sim_on, step, tiny

FIRE_STEP = 31    # static seed 0: not a CCA step (31 % 6 != 0) nor a BA step (odd)
FAIL_STEP = 20    # static seed 0, scripted: UAV 0 holds hotspot 1 from step 18
FIRE = {"fire": {"x_km": 40.0, "y_km": 62.0, "intensity": 3500.0, "priority": 9, "at_step": FIRE_STEP}}
FAILURE = {"failure": {"uav": 0, "repair_steps": 12, "at_step": FAIL_STEP}}


@pytest.fixture(scope="module")
def static():
    return load_scenario("static")


def _write(tmp_path, items, name="inject.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(items))
    return path


@pytest.mark.parametrize("items, says", [
    ({"fire": {}}, "expected a list"),
    ([{"fire": {"x_km": 1, "y_km": 1, "intensity": 3000}, "failure": {"uav": 0}}], "expected one key"),
    ([{"flood": {"at_step": 3}}], "kind 'flood'"),
    ([{"fire": {"x_km": "west", "y_km": 1, "intensity": 3000, "at_step": 3}}], "$.x_km"),
    ([{"fire": {"x_km": 101, "y_km": 1, "intensity": 3000, "at_step": 3}}], "field `x_km` is 101"),
    ([{"fire": {"x_km": 1, "y_km": 1, "intensity": 50, "at_step": 3}}], "field `intensity` is 50"),
    ([{"fire": {"x_km": 1, "y_km": 1, "intensity": 3000, "priority": 11, "at_step": 3}}], "$.priority"),
    ([{"fire": {"x_km": 1, "y_km": 1, "intensity": 3000}}], "`at_step` is required"),
    ([{"fire": {"x_km": 1, "y_km": 1, "intensity": 3000, "at_step": 0}}], "$.at_step"),
    ([{"fire": {"x_km": 1, "y_km": 1, "intensity": 3000, "at_step": 1200}}], "field `at_step` is 1200"),
    ([{"fire": {"x_km": 1, "y_km": 1, "intensity": 3000, "at_step": 3, "colour": "red"}}], "colour"),
    ([{"failure": {"uav": 10, "at_step": 3}}], "field `uav` is 10"),
    ([{"failure": {"uav": 1, "repair_min": 5, "repair_steps": 30, "at_step": 3}}], "not both"),
    ([{"link": {"action": "sever", "base": 0, "peer": "cca", "at_step": 3}}], "$.action"),
    ([{"link": {"action": "cut", "base": 3, "peer": "cca", "at_step": 3}}], "field `base` is 3"),
    ([{"link": {"action": "cut", "base": 1, "peer": "uav_0", "at_step": 3}}], "belongs to base 0"),
    ([{"link": {"action": "cut", "base": 1, "peer": "ba_2", "at_step": 3}}], "expected cca, uav_<i> or all"),
])
def test_a_bad_injection_is_refused_naming_the_item_and_field(static, tmp_path, items, says):
    with pytest.raises(InjectionError) as e:
        load_injections(_write(tmp_path, items), static)
    assert says in str(e.value)
    if isinstance(items, list) and says != "expected one key":
        assert "[0]" in str(e.value)  # which item


def test_unreadable_and_non_yaml_files_are_refused(static, tmp_path):
    with pytest.raises(InjectionError, match="No such file"):
        load_injections(tmp_path / "missing.yaml", static)
    bad = tmp_path / "bad.yaml"
    bad.write_text("- fire: {x_km: [\n")
    with pytest.raises(InjectionError, match="not YAML"):
        load_injections(bad, static)


def test_firefight_sim_refuses_a_bad_file_with_exit_status_2(tmp_path, capsys):
    path = _write(tmp_path, [{"failure": {"uav": 99, "at_step": 3}}])
    assert main(["sim", "--method", "scripted", "--inject", str(path)]) == 2
    assert "field `uav` is 99" in capsys.readouterr().err


def test_injected_fire_appears_at_its_step_as_an_arrival_does(tmp_path):
    """Core: the fire is present from at_step on, a `new_hotspot` event above 3000 and none at 3000;
    counted as an arrival (containment's denominator); refused in a no-fly zone or for a past step."""
    sc = tiny(tmp_path, n_hot=1, hotspots={"injected_capacity": 2})
    lay = layout(sc, [[0, 0]], [[30, 0]], [[40, 0]], [3000.0])
    sim = sim_on(sc, lay)
    k = sim.schedule_hotspot(0, 42.0, 3.0, 3500.0, 7, 5)
    k2 = sim.schedule_hotspot(0, 45.0, 3.0, 3000.0, 2, 8)
    assert (k, k2) == (1, 2)
    with pytest.raises(ValueError, match="no hotspot identity left"):
        sim.schedule_hotspot(0, 41.0, 3.0, 3500.0, 7, 9)
    fired = []
    for t in range(1, 10):
        step(sim)
        fired.append((t, sim.event_causes(), bool(sim.hi[0, k, C.PRESENT]), bool(sim.hi[0, k2, C.PRESENT])))
    assert [t for t, ev, _, _ in fired if "new_hotspot" in ev] == [5]  # 3000 at step 8 is not above
    assert [t for t, _, p, _ in fired if p][0] == 5 and [t for t, _, _, p in fired if p][0] == 8
    assert sim.ei[0, C.ARRIVALS] == 2 and sim.ef[0, C.DENOM_I] == 3000.0 + 3500.0 + 3000.0
    assert sim.hi[0, k, C.PRIORITY] == 7 and sim.hf[0, k, C.HX] == 42.0
    assert np.isfinite(sim.site_dist[0, sim.site_index("hotspot", k), 0])
    with pytest.raises(ValueError, match="is not after"):
        sim.schedule_hotspot(0, 41.0, 3.0, 3500.0, 7, 9)
    walled = tiny(tmp_path, n_hot=1, nofly={"zones": 1, "ravines": 0})
    square = [[10, 10], [20, 10], [20, 20], [10, 20]]
    sim = sim_on(walled, layout(walled, [[0, 0]], [[30, 0]], [[40, 0]], [3000.0], polygons=[square]))
    with pytest.raises(ValueError, match="inside no-fly polygon 0"):
        sim.schedule_hotspot(0, 15.0, 15.0, 3500.0, 5, 3)
    assert sim.injected[0] == 0  # a refused fire takes no identity


def test_injected_failure_on_the_ground_repairs_for_its_own_time(tmp_path):
    sc = tiny(tmp_path, n_uav=2)
    sim = sim_on(sc, layout(sc, [[0, 0]], [[30, 0]], [[40, 0]], [3000.0]))
    step(sim)
    sim.fail_now(0, 1, 4)
    assert sim.event_causes() == ["uav_failure"] and sim.ei[0, C.FAILURES] == 1
    assert sim.ui[0, 1, C.STATUS] == C.ST_REPAIRING
    failed = []
    for _ in range(6):
        step(sim)
        failed.append(int(sim.ui[0, 1, C.FAILED]))
    assert failed == [1, 1, 1, 0, 0, 0]  # 4 steps unavailable from the failure's own step


def test_nothing_injected_leaves_the_trajectory_as_without_the_kept_identities(static, tmp_path):
    """The identities kept for injected fires are not part of an episode that injects none: the
    trajectory hash and every metric equal those of a scenario that keeps none."""
    from firefight.evaluation.methods import make_method
    none_kept = load_scenario(path=_write(tmp_path, {"extends": "static", "name": "static",
                                                     "hotspots": {"injected_capacity": 0}}, "sc.yaml"))
    a = make_method("reference", static).run(0).metrics
    b = make_method("reference", none_kept).run(0).metrics
    assert a == b


def _run(scenario, items, seed=0, steps=None):
    """Run the scripted hierarchy with injections; per step: (CCA decided, BAs decided, the
    assignment published, each UAV's task as published, the causes of E_t)."""
    env = HierarchicalEnv(scenario, injections=parse_injections(items, scenario))
    method = scripted(env.caps)
    env.use(method.policies, method.greedy)
    env.reset(seed)
    per_step = {}
    tasks = {}
    while not env.done and (steps is None or env.t < steps):
        events = list(env.sim.event_causes())
        failed, at_base = env.sim.ui[0, :, C.FAILED].copy(), env.sim.ui[0, :, C.AT_BASE].copy()
        for level in LEVELS:
            agents = env.agents[level]
            env.act(level, {t.agent: agents[t.agent].choose(t) for t in env.observe(level)})
        log = env.finished_log
        for m in log.messages:
            if isinstance(m, BaTask):
                tasks[m.uav] = m.hotspot
        assignment = [dict(zip(m.hotspot_id, m.base)) for m in log.messages if isinstance(m, CcaAssignment)]
        per_step[log.step] = {"cca": bool(log.decided.get("cca")), "ba": log.decided.get("ba", []),
                              "assignment": assignment[0] if assignment else None, "tasks": dict(tasks),
                              "events": events, "dropped": len(log.dropped),
                              "failed": failed, "at_base": at_base}
    return env, per_step


def test_injected_fire_mid_episode_makes_the_cca_replan_at_that_step_and_a_uav_takes_it(static):
    env, steps = _run(static, [FIRE], steps=FIRE_STEP + 12)
    k = env.sim.n_scheduled  # the first identity kept for injected fires
    at = steps[FIRE_STEP]
    assert at["events"] == ["new_hotspot"]
    assert at["cca"] and FIRE_STEP % 6 != 0                       # event-driven, not its 60 s rhythm
    assert at["ba"] == [0, 1, 2] and steps[FIRE_STEP + 1]["ba"] == [0, 1, 2]  # at the event and 10 s later
    assert steps[FIRE_STEP + 2]["ba"] == [] and steps[FIRE_STEP + 3]["ba"] == [0, 1, 2]  # then every 20 s
    assert k in at["assignment"] and all(k not in (s["assignment"] or {}) for t, s in steps.items() if t < FIRE_STEP)
    assert k in at["tasks"].values()                              # a UAV is tasked with it at once
    _, quiet = _run(static, [], steps=FIRE_STEP + 2)
    assert not quiet[FIRE_STEP]["cca"] and quiet[FIRE_STEP]["ba"] == []  # without it: no decision then


def test_injected_failure_takes_the_uav_out_its_hotspot_is_reassigned_and_it_returns(static):
    env, steps = _run(static, [FAILURE], steps=FAIL_STEP + 60)
    hotspot = steps[FAIL_STEP - 1]["tasks"][0]
    assert hotspot >= 0                                           # UAV 0 was on a hotspot
    at = steps[FAIL_STEP]
    assert at["events"] == ["uav_failure"] and at["cca"] and at["ba"] == [0, 1, 2]
    assert steps[FAIL_STEP + 1]["ba"] == [0, 1, 2] and FAIL_STEP % 2 == 0  # 10 s later: event-driven (odd step)
    assert at["tasks"][0] == -1                                   # its base takes the task back ...
    assert hotspot in [h for i, h in at["tasks"].items() if i != 0]  # ... and gives it to another UAV
    failed = [t for t, s in steps.items() if s["failed"][0]]
    assert failed[0] == FAIL_STEP and failed == list(range(FAIL_STEP, failed[-1] + 1))
    landed = next(t for t in failed if steps[t]["at_base"][0])    # it flew home ...
    back = failed[-1] + 1
    assert back - landed == 12 and not steps[back]["failed"][0]   # ... and is repaired in its 12 steps
    assert env.host.schedule.log == [{"step": FAIL_STEP, "kind": "failure", "uav": 0}]


def test_link_injections_cut_and_restore_the_bus(static):
    items = [{"link": {"action": "cut", "base": 1, "peer": "all", "at_step": 10}},
             {"link": {"action": "restore", "base": 1, "peer": "all", "at_step": 20}}]
    env, steps = _run(static, items, steps=26)
    assert all(steps[t]["dropped"] == 0 for t in range(10))
    assert all(steps[t]["dropped"] > 0 for t in range(10, 20))   # every step: UAV statuses to BA 1 at least
    assert all(steps[t]["dropped"] == 0 for t in range(20, 26))


def test_injected_runs_are_deterministic_and_differ_from_the_plain_run(static):
    env = HierarchicalEnv(static, injections=parse_injections([FIRE, FAILURE], static))
    a = run_hierarchy(env, scripted(env.caps), 0).metrics
    b = run_hierarchy(env, scripted(env.caps), 0).metrics
    plain = run_hierarchy(HierarchicalEnv(static), scripted(env.caps), 0).metrics
    assert a == b and a["trajectory_sha256"] != plain["trajectory_sha256"]
    assert a["injections"] == {"fire": 1, "failure": 1, "link": 0}
    assert a["arrivals"] == 1 and a["failures"] == 1 and a["hotspots_total"] == 9
    assert a["events_by_cause"]["new_hotspot"] == 1 and a["events_by_cause"]["uav_failure"] == 1


def test_firefight_sim_and_eval_inject(static, tmp_path, capsys):
    path = _write(tmp_path, [FIRE, FAILURE])
    out = tmp_path / "m.json"
    png = tmp_path / "map.png"
    assert main(["sim", "--method", "scripted", "--inject", str(path), "--json", str(out), "--render", str(png)]) == 0
    assert png.stat().st_size > 0  # the map draws the injected fire with the layout's
    m = json.loads(out.read_text())
    env = HierarchicalEnv(static, injections=load_injections(path, static))
    assert m == run_hierarchy(env, scripted(env.caps), 0).metrics | {"method": "scripted"}
    assert main(["eval", "--methods", "scripted,reference", "--runs", "1", "--workers", "1", "--quiet",
                 "--inject", str(path), "--out", str(tmp_path / "ev")]) == 0
    rows = (tmp_path / "ev" / "rows.csv").read_text()
    assert m["trajectory_sha256"] in rows
    cut = _write(tmp_path, [{"link": {"action": "cut", "base": 1, "peer": "cca", "at_step": 3}}], "cut.yaml")
    assert main(["sim", "--method", "reference", "--inject", str(cut)]) == 2
    assert "no links to cut" in capsys.readouterr().err


def test_a_request_during_the_episode_equals_the_same_injection_in_a_file(static):
    """What the simulator node's services do (SimulatorHost.request): a fire and a failure asked
    for at step 10 give the episode of the file read before the start, hash included; a refused
    request changes nothing and says why."""
    env = HierarchicalEnv(static)
    method = scripted(env.caps)
    env.use(method.policies, method.greedy)
    env.reset(0)
    digest = __import__("hashlib").sha256(state_bytes(env.sim, 0))
    replies = []
    while not env.done:
        if env.t == 10:
            replies.append(env.host.request("fire", dict(FIRE["fire"])))
            replies.append(env.host.request("failure", dict(FAILURE["failure"])))
            replies.append(env.host.request("failure", {"uav": 12}))
            replies.append(env.host.request("fire", {"x_km": 40, "y_km": 62, "intensity": 3500, "at_step": 9}))
            replies.append(env.host.request("link", {"action": "cut", "base": 1, "peer": "uav_0"}))
        for level in LEVELS:
            agents = env.agents[level]
            env.act(level, {t.agent: agents[t.agent].choose(t) for t in env.observe(level)})
        digest.update(state_bytes(env.sim, 0))
    assert replies[0] == (True, f"fire as hotspot {env.sim.n_scheduled} at step {FIRE_STEP}: (40, 62) km, "
                                "intensity 3500, priority 9")
    assert replies[1] == (True, f"uav_0 fails at step {FAIL_STEP}, repaired 12 steps after landing")
    assert replies[2] == (False, "request.failure: field `uav` is 12, there are 10 UAVs")
    assert replies[3] == (False, "field `at_step` is 9, step 10 has already been published")
    assert not replies[4][0] and "belongs to base 0" in replies[4][1]
    from sim_node.metrics import episode_metrics
    by_request = episode_metrics(env.sim, 0) | {"trajectory_sha256": digest.hexdigest()}
    filed = HierarchicalEnv(static, injections=parse_injections([FIRE, FAILURE], static))
    expected = run_hierarchy(filed, scripted(filed.caps), 0).metrics
    assert by_request == {k: v for k, v in expected.items() if k not in ("method", "injections")}
