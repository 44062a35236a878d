"""The graph's life: nodes killed mid-episode and restarted resynchronise from the latched topics;
a policy exported for another observation spec is refused naming both hashes; bad parameters
stop a node at start with the parameter named; bad messages never crash a running node nor change
its state; Ctrl-C or a killed launcher leaves no process; the ROS package metadata resolves."""

import configparser
import importlib
import json
import os
import re
import signal
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("torch")

from firefight.cli import main as firefight  # noqa: E402
from firefight_msgs_json import VERSION  # noqa: E402
from firefight_ros.graph import Graph, GraphConfig  # noqa: E402
from rosgraph import (EQUIVALENCE_TIMEOUT_S, REPO, Watcher, env_for, processes_with,  # noqa: E402
                      run_graph, wait_for)
from sim_node import core as C  # noqa: E402
from sim_node.scenario import load_scenario  # noqa: E402
from simkit import scenario as user_scenario  # noqa: E402
from firefight.training.export import export_random  # noqa: E402


def _trace(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def _msgs(lines, schema, **match):
    for line in lines:
        for m in line["messages"]:
            if m["schema"] == f"firefight/{schema}" and all(m.get(k) == v for k, v in match.items()):
                yield line["step"], m


def _task_over(world, task, base, assignment, i_safe):
    """BaseAgent's rule (base_node/ba.py::end_tasks) on what the world state shows."""
    i, k = task["uav"], task["hotspot"]
    if k < 0:
        return True
    present = dict(zip(world["hotspot_id"], world["hotspot_intensity"]))
    on_its_way = world["uav_task"][i] == C.GOTO_HOTSPOT and world["uav_target"][i] == k
    return (k not in present or present[k] <= i_safe or world["uav_drops"][i] > task["drops_at_tasking"]
            or world["uav_failed"][i] or (assignment.get(k) != base and not on_its_way))


def test_killed_nodes_rejoin_from_the_latched_topics_and_keep_their_tasks(tmp_path, domain_id, monkeypatch):
    """A tasked UAV's node (one not of base 1), then base 1's, are killed (SIGKILL) while they hold
    tasks, and started again: the UAV once the simulator has timed out on it, the base once its
    UAVs and the CCA have lost it (QoS liveliness) and stopped waiting for it. From the step after
    the restarted node's first command there is no timeout; the UAV's first status carries its task
    in force before the kill; the base's UAVs kept its tasks while it was down, the restarted base
    took back those not over, and its UAVs saw it back."""
    base = 1
    base_uavs = [4, 5, 6]
    others = [0, 1, 2, 3, 7, 8, 9]  # static: UAVs 0-3 at base 0, 4-6 at base 1, 7-9 at base 2
    trace = tmp_path / "graph.jsonl"
    # static seed 35 runs to the step limit (a layout the fires outgrow): with 60 min (360 steps) the
    # episode outlasts both restarts, however slowly a loaded machine starts the nodes again (on seed
    # 0 it ended 168 steps in, once, before the restarted base had published)
    user_scenario(tmp_path, time={"step_limit_min": 60})
    # UDP only: a node SIGKILLed in the middle of a shared-memory publish can leave Fast DDS's
    # interprocess port mutex held, and the simulator then blocks in its next publish (seen once in
    # 5 loaded runs: SharedMemManager::Port::regenerate_port -> interprocess_mutex::lock)
    monkeypatch.setenv("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
    # the simulator must time out on the killed UAV, so the lockstep timeout stays finite; 10 s (the
    # live nodes answer in ~10-50 ms a step, well under a second loaded) so that a live node is never
    # taken for a dead one, which the no-timeout assertions below would count; it was 3 s
    cfg = GraphConfig(scenario_file=str(tmp_path / "scenario.yaml"), seed=35, domain_id=domain_id,
                      lockstep_timeout_s=10.0, trace_file=str(trace), run_dir=str(tmp_path / "run"))
    graph = Graph(cfg)
    watch = Watcher(domain_id, [f"/firefight/uav_{i}/status" for i in range(10)])
    graph.start()
    try:
        def tasked(*uavs):
            return any(watch.latest.get(f"/firefight/uav_{i}/status", {}).get("hotspot", -1) >= 0 for i in uavs)
        sim_log = graph.run_dir / "logs" / "sim.log"

        def timeouts_on(uavs):  # the simulator's own account: "lockstep timeout at step t: no command from uav_i, ..."
            lines = sim_log.read_text(errors="replace").splitlines() if sim_log.exists() else []
            return sum(1 for line in lines if "lockstep timeout at step" in line
                       and any(re.search(rf"\buav_{i}\b", line.split("no command from", 1)[-1]) for i in uavs))

        def lost(peer, by):  # the nodes' own account: "uav_4: ba_1 lost (liveliness): not waiting for it"
            return all(f"{n}: {peer} lost (liveliness)" in graph.log_tail(n, 100_000) for n in by)

        def down_until(name, noticed, what):  # kill; start again once the graph has noticed
            graph.kill(name)
            killed = watch.step
            wait_for(noticed, 300, f"{what} while {name} is down")
            graph.spawn(name)
            return killed

        # which UAVs hold tasks when depends on the episode; take the first one tasked from step 15
        uav, = wait_for(lambda: watch.step >= 15 and [i for i in others if tasked(i)][:1], 300,
                        "a UAV not of base 1 holding a task")
        before = timeouts_on([uav])
        # watch.step > killed is not enough: the node's command for the current step may be in already
        killed_uav = down_until(f"uav_{uav}", lambda: timeouts_on([uav]) > before, "a lockstep timeout")
        wait_for(lambda: watch.step >= killed_uav + 25 and tasked(*base_uavs), 300, "a task at base 1")
        # its UAVs and the CCA wait for its messages until its writers' liveliness lapses
        killed_base = down_until(f"ba_{base}", lambda: lost(f"ba_{base}", ["cca"] + [f"uav_{i}" for i in base_uavs]),
                                 "its peers losing it")
        result = graph.wait(600)
    finally:
        watch.close()
        graph.stop()
    assert graph.alive() == [] and processes_with(str(graph.params_file)) == []
    lines = _trace(trace)
    worlds = {s: m for s, m in _msgs(lines, "world_state")}
    boots = {}
    for name in (f"uav_{uav}", f"ba_{base}"):
        boots[name] = sorted({m["boot_id"] for _, m in _msgs(lines, "uav_command" if name.startswith("uav")
                                                              else "ba_summary", sender=name)})
        assert len(boots[name]) == 2, (name, boots[name])  # before and after the restart
    rejoin_uav = min(s for s, _ in _msgs(lines, "uav_command", sender=f"uav_{uav}", boot_id=boots[f"uav_{uav}"][1]))
    rejoin_base = min(s for s, _ in _msgs(lines, "ba_summary", sender=f"ba_{base}", boot_id=boots[f"ba_{base}"][1]))
    timeouts = result["graph"]["timeouts"]
    assert timeouts and all(t["step"] <= rejoin_uav or killed_base <= t["step"] + 1 for t in timeouts), timeouts
    assert [t for t in timeouts if t["step"] > rejoin_base] == []
    assert [t for t in timeouts if rejoin_uav < t["step"] < killed_base - 1] == []
    # the simulator stepped on without the killed UAV (a loaded machine may make another node late too)
    assert any(uav in t["missing_uavs"] for t in timeouts if t["step"] <= rejoin_uav), timeouts
    # the restarted UAV took its task back from its base's latched task
    step, status = next(_msgs(lines, "uav_status", sender=f"uav_{uav}", boot_id=boots[f"uav_{uav}"][1]))
    last_task = [m for s, m in _msgs(lines, "ba_task", uav=uav) if s <= step][-1]
    assert (status["hotspot"], status["drops_at_tasking"]) == (last_task["hotspot"], last_task["drops_at_tasking"])
    assert status["hotspot"] >= 0
    # while base 1 was down its UAVs kept the tasks it had given them (the fallback), and the
    # restarted base took back those not over from their latched statuses (BaseAgent.restore,
    # tests/test_inbox.py); with its peers no longer waiting, the episode ran on meanwhile
    i_safe = C.FireFightSim(load_scenario(path=tmp_path / "scenario.yaml"), 1).params[C.P_I_SAFE]
    old = {i: [m for s, m in _msgs(lines, "ba_task", uav=i, boot_id=boots[f"ba_{base}"][0])][-1] for i in base_uavs}
    held = 0
    for i in base_uavs:
        statuses = [m for s, m in _msgs(lines, "uav_status", sender=f"uav_{i}") if old[i]["step"] < s < rejoin_base]
        assert statuses and all((m["hotspot"], m["drops_at_tasking"]) == (old[i]["hotspot"], old[i]["drops_at_tasking"])
                                for m in statuses), i
        held += old[i]["hotspot"] >= 0
        s, new = next(_msgs(lines, "ba_task", uav=i, boot_id=boots[f"ba_{base}"][1]))
        assignment = [m for t, m in _msgs(lines, "cca_assignment") if t <= s][-1]
        if old[i]["hotspot"] >= 0 and not _task_over(worlds[s], old[i], base, dict(zip(assignment["hotspot_id"],
                                                                                         assignment["base"])), i_safe):
            assert (new["hotspot"], new["drops_at_tasking"]) == (old[i]["hotspot"], old[i]["drops_at_tasking"])
    assert held >= 1
    assert result["metrics"]["steps"] > rejoin_base
    for i in base_uavs:  # its UAVs lost it, then saw it back (its new writers alive)
        log = graph.log_tail(f"uav_{i}", 100_000)
        assert f"uav_{i}: ba_{base} is back" in log[log.index(f"uav_{i}: ba_{base} lost (liveliness)"):]


def _tampered_policy(tmp_path):
    folder = tmp_path / "policy"
    meta = export_random(folder, "static", seed=0)
    meta["obs_spec_hash"] = "0123456789abcdef"
    (folder / "policy.json").write_text(json.dumps(meta))
    return folder, export_random(tmp_path / "good", "static")["obs_spec_hash"]


def test_a_policy_for_another_observation_spec_is_refused_naming_both_hashes(tmp_path, domain_id, capsys):
    folder, ours = _tampered_policy(tmp_path)
    node = subprocess.run([sys.executable, "-m", "uav_node.node", "--ros-args", "-p", "uav_id:=3",
                           "-p", f"policy:={folder}"], env=env_for(domain_id), capture_output=True, text=True,
                          timeout=120)
    assert node.returncode == 2
    assert "parameter policy" in node.stderr and "0123456789abcdef" in node.stderr and ours in node.stderr
    assert firefight(["sim", "--method", f"hmappo={folder}"]) == 2
    err = capsys.readouterr().err
    assert "0123456789abcdef" in err and ours in err
    launch = subprocess.run([sys.executable, "ros2_ws/launch.py", "--policy", str(folder), "--domain-id",
                             str(domain_id), "--quiet", "--run-dir", str(tmp_path / "run")], cwd=REPO,
                            capture_output=True, text=True, timeout=300, env=env_for(domain_id))
    assert launch.returncode == 2 and "0123456789abcdef" in launch.stderr and ours in launch.stderr
    assert processes_with(str(tmp_path / "run")) == []


@pytest.mark.parametrize("module, args, expected", [
    ("uav_node.node", ["-p", "uav_id:=12"], "parameter uav_id is 12; this scenario has 10"),
    ("uav_node.node", [], "parameter uav_id is -1"),
    ("base_node.node", ["-p", "base_id:=one"], "parameter base_id"),
    ("sim_node.node", ["-p", "mode:=fast"], "parameter mode is 'fast': expected one of lockstep, realtime"),
    ("sim_node.node", ["-p", "lockstep_timeout_s:=-2.0"], "parameter lockstep_timeout_s is -2.0"),
    ("sim_node.node", ["-p", "inject_file:=/nowhere.yaml"], "parameter inject_file: /nowhere.yaml: No such file"),
    ("command_center_node.node", ["-p", "suite:=big"], "parameter suite: unknown suite 'big'"),
    ("command_center_node.node", ["-p", "policy:=/nowhere"], "parameter policy: /nowhere: not a policy folder"),
])
def test_a_bad_parameter_stops_the_node_at_start_naming_it(module, args, expected, domain_id):
    node = subprocess.run([sys.executable, "-m", module, "--ros-args", *args], env=env_for(domain_id),
                          capture_output=True, text=True, timeout=120)
    assert node.returncode == 2 and expected in node.stderr, node.stderr


def test_bad_messages_never_crash_a_running_node_nor_change_its_state(tmp_path, domain_id):
    """Malformed JSON, a wrong schema, an out-of-range index and a stale sender are published to
    every kind of node while the composed graph runs; each is logged with the reason and dropped,
    and the episode is the in-process one (the same trajectory hash), with no timeout."""
    import rclpy
    from std_msgs.msg import String

    from firefight.evaluation.methods import make_method
    from firefight_ros.qos import profile
    from firefight_msgs_json.topics import TASK_QOS
    # a whole static episode that runs to the step limit (seed 35: 1200 steps), so the test's own
    # participants, whose discovery can lag the graph by ~200 steps on a loaded machine, match and
    # inject while it runs (seed 5, 252 steps, was over before they matched in a CI run)
    expected = make_method("scripted", load_scenario("static")).run(35).metrics
    graph = Graph(GraphConfig(suite="static", seed=35, composed=True, domain_id=domain_id,
                              lockstep_timeout_s=EQUIVALENCE_TIMEOUT_S, run_dir=str(tmp_path / "run")))
    watch = Watcher(domain_id)
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx, domain_id=domain_id)
    node = rclpy.create_node("intruder", context=ctx)
    topics = ["/firefight/uav_3/task", "/firefight/ba_1/summary", "/firefight/cca/assignment",
              "/firefight/uav_5/command", "/firefight/uav_4/status", "/firefight/world_state"]
    pubs = {t: node.create_publisher(String, t, profile(TASK_QOS)) for t in topics}
    # this build's version, so each message is refused for what the test corrupts (the status below: an old version)
    env = {"schema": "firefight/ba_task", "version": VERSION, "sender": "ba_0", "boot_id": 1, "seq": 1, "step": 3}
    bad = {
        "/firefight/uav_3/task": ['{"schema": "firefight/ba_task", "version"',
                                  json.dumps({**env, "episode_id": "static/35", "base": 0, "uav": 3, "hotspot": 99,
                                              "drops_at_tasking": 0, "sender": "ba_9", "boot_id": 10**18})],
        "/firefight/ba_1/summary": [json.dumps({**env, "schema": "firefight/ba_summary"})],
        "/firefight/cca/assignment": [json.dumps({**env, "schema": "firefight/cca_assignment", "sender": "cca",
                                                  "episode_id": "static/35", "hotspot_id": [0, 1], "base": [0, 0]}),
                                      json.dumps({**env, "schema": "firefight/cca_assignment", "sender": "cca",
                                                  "boot_id": 10**18, "episode_id": "static/35", "hotspot_id": [0, 1],
                                                  "base": [7, 0]})],
        "/firefight/uav_5/command": ["not json", json.dumps({**env, "schema": "firefight/uav_command"})],
        "/firefight/uav_4/status": [json.dumps({**env, "schema": "firefight/uav_status", "version": 1, "sender": "uav_4",
                                                "episode_id": "static/35", "uav": 4, "base": 1, "status": 0,
                                                "fuel_kg": 1.0, "water_kg": 0.0, "hotspot": -1,
                                                "drops_at_tasking": 0})],
        "/firefight/world_state": ['{"schema": "firefight/world_state", "uav_x": [NaN]}'],
    }
    # what the nodes log on hearing the first payload of each topic that has a second
    first_heard = ("uav_3: dropped a message: firefight/ba_task: not valid JSON",
                   "ba_1: dropped firefight/cca_assignment from cca (boot_id 1, seq 1) is from an earlier boot",
                   "sim: dropped a command: firefight/uav_command: not valid JSON")
    graph.start()
    try:
        wait_for(lambda: watch.step >= 5, 300, "the episode under way")
        wait_for(lambda: all(p.get_subscription_count() > 0 for p in pubs.values()), 300, "the intruder matched")
        assert watch.step < 600, watch.step  # more than half the episode left: the bad messages land mid-episode
        # a topic keeps one message (depth 1): two written back to back can reach the reader as
        # the second alone, so each topic's second payload goes out once its first has been heard
        # (its drop logged)
        for topic, payloads in bad.items():
            pubs[topic].publish(String(data=payloads[0]))
        log_file = graph.run_dir / "logs" / "container.log"
        wait_for(lambda: all(line in log_file.read_text(errors="replace") for line in first_heard), 120,
                 "the first payloads' drops logged")
        for topic, payloads in bad.items():
            for data in payloads[1:]:
                pubs[topic].publish(String(data=data))
        result = graph.wait(300)
    finally:
        watch.close()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        graph.stop()
    assert result["metrics"]["trajectory_sha256"] == expected["trajectory_sha256"]
    assert result["metrics"]["J"] == expected["J"] and result["graph"]["lockstep_timeouts"] == 0
    log = (graph.run_dir / "logs" / "container.log").read_text()
    for reason in ("uav_3: dropped a message: firefight/ba_task: not valid JSON",
                   "uav_3: refused firefight/ba_task from ba_9: firefight/ba_task: field `$.hotspot` is 99",
                   "cca: dropped a message: firefight/ba_summary: Object missing required field `episode_id`",
                   "ba_1: dropped firefight/cca_assignment from cca (boot_id 1, seq 1) is from an earlier boot",
                   "ba_1: refused firefight/cca_assignment from cca: firefight/cca_assignment: hotspot id or base 7",
                   "sim: dropped a command: firefight/uav_command: not valid JSON",
                   "ba_1: dropped a message: firefight/uav_status: field `$.version` is 1",
                   "not valid JSON"):
        assert reason in log, reason
    assert "Traceback" not in log


def _launch(domain_id, run_dir, *args):
    return subprocess.Popen([sys.executable, "ros2_ws/launch.py", "--domain-id", str(domain_id), "--quiet",
                             "--run-dir", str(run_dir), *args], cwd=REPO, env=env_for(domain_id),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("how, when", [("ctrl-c", "mid-episode"), ("launcher killed", "mid-start-up")])
def test_stopping_the_launcher_leaves_no_process(how, when, tmp_path, domain_id):
    """Stopped mid-start-up (as soon as its 15 processes exist) or mid-episode (once the simulator
    logs that every node matched): no node is left either way."""
    run_dir = tmp_path / "run"
    launch = _launch(domain_id, run_dir)
    pids = wait_for(lambda: (p := processes_with(str(run_dir / "params.yaml"))) and len(p) == 15 and p, 120,
                    "15 node processes")
    for pid in pids:  # every node on the run's domain, discovering on this machine only
        env = dict(kv.split("=", 1) for kv in open(f"/proc/{pid}/environ").read().split("\0") if "=" in kv)
        assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and env["ROS_DOMAIN_ID"] == str(domain_id)
    if when == "mid-episode":  # else at once: mid-start-up, the nodes not yet matched
        sim_log = run_dir / "logs" / "sim.log"
        wait_for(lambda: sim_log.exists() and "every node matched" in sim_log.read_text(errors="replace"), 300,
                 "the episode to start")
    launch.send_signal(signal.SIGINT if how == "ctrl-c" else signal.SIGKILL)
    out, err = launch.communicate(timeout=60)
    if how == "ctrl-c":
        assert launch.returncode == 130 and "interrupted; stopping every node" in err
    wait_for(lambda: processes_with(str(run_dir / "params.yaml")) == [] or None, 20, "every node to exit")


def test_a_finished_launch_prints_the_metrics_and_leaves_no_process(tmp_path, domain_id):
    user_scenario(tmp_path, time={"step_limit_min": 3})
    run_dir = tmp_path / "run"
    launch = _launch(domain_id, run_dir, "--scenario", str(tmp_path / "scenario.yaml"), "--seed", "5",
                     "--json", str(tmp_path / "out.json"))
    out, err = launch.communicate(timeout=300)
    assert launch.returncode == 0, err
    assert "on the ROS 2 graph (15 processes), 18 steps" in out and "  J " in out and "lockstep_timeouts" in out
    saved = json.loads((tmp_path / "out.json").read_text())
    assert saved["metrics"]["steps"] == 18 and saved["graph"]["lockstep_timeouts"] == 0
    assert set(saved["graph"]["rss_mb"]) == {"cca", "ba_0", "ba_1", "ba_2"} | {f"uav_{i}" for i in range(10)}
    assert processes_with(str(run_dir / "params.yaml")) == []


def test_the_ros_package_metadata_parses_and_every_entry_point_resolves():
    pkg = REPO / "ros2_ws" / "src" / "firefight"
    root = ET.parse(pkg / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3" and root.findtext("name") == "firefight"
    assert root.find("export").findtext("build_type") == "ament_python"
    assert {"rclpy", "std_msgs", "rosgraph_msgs"} <= {e.text for e in root.findall("exec_depend")}
    assert (pkg / "resource" / "firefight").is_file()
    cfg = configparser.ConfigParser()
    cfg.read(pkg / "setup.cfg")
    assert cfg["install"]["install_scripts"] == "$base/lib/firefight"
    scripts = dict(line.split(" = ") for line in cfg["options.entry_points"]["console_scripts"].strip().splitlines())
    assert set(scripts) == {"sim_node", "command_center_node", "base_node", "uav_node", "container"}
    for name, target in scripts.items():
        module, func = target.split(":")
        assert callable(getattr(importlib.import_module(module), func)), name
    setup = (pkg / "setup.py").read_text()
    for package in ("sim_node", "uav_node", "firefight_ros", "training"):
        assert f'"{package}"' in setup


def test_no_ros_outside_the_node_files():
    """The simulator core and the agents import no ROS: rclpy only in node files and ros2_ws/."""
    allowed = {"node.py"}
    offenders = []
    for path in REPO.rglob("*.py"):
        rel = path.relative_to(REPO)
        if rel.parts[0] in (".venv", "tests", "ros2_ws", "bench") or rel.parts[0].startswith("."):
            continue
        text = path.read_text()
        if re.search(r"^\s*(import|from)\s+rclpy\b", text, re.M) and not (
                path.name in allowed or path.name.endswith("_node.py") or path.name.startswith("ros_")):
            offenders.append(str(rel))
    assert offenders == []
    ros_import = re.compile(r"^\s*(import|from)\s+(rclpy|std_msgs|rosgraph_msgs|rcl_interfaces)\b", re.M)
    # the layout since firefight.levels / firefight.runtime (hierarchy/ split), evaluation and baselines
    # under firefight/: a folder that is gone is an error here, not a check skipped
    for folder in ("sim_node", "firefight", "firefight/levels", "firefight/runtime", "command_center_node",
                   "base_node", "uav_node", "firefight_msgs_json", "training", "firefight/evaluation",
                   "firefight/baselines"):
        for f in os.listdir(REPO / folder):
            if f.endswith(".py") and f != "node.py":
                assert not ros_import.search((REPO / folder / f).read_text()), f"{folder}/{f}"
