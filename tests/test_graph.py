"""The ROS 2 graph (separate processes over DDS, or all in one) reproduces the in-process runner
exactly in lockstep: the same metrics, and `firefight diff` finds no divergence between the two
traces, with zero lockstep timeouts; for the scripted hierarchy and for exported TorchScript
policies. Short static episodes (6 min of sim time: 36 steps, 6 CCA and 18 BA decision steps)."""

import json
import subprocess
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("torch")

from firefight.evaluation.methods import make_method  # noqa: E402
from firefight.cli import main as firefight  # noqa: E402
from firefight_ros.graph import GraphConfig  # noqa: E402
from rosgraph import EQUIVALENCE_TIMEOUT_S, run_graph, start_stock_subscriber, wait_for  # noqa: E402
from sim_node.tracediff import first_divergence  # noqa: E402
from simkit import scenario as user_scenario  # noqa: E402
from firefight.training.export import export_random  # noqa: E402


@pytest.fixture(scope="module")
def policy_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("policy")
    export_random(out, "static", seed=3)
    return out


def short_static(tmp_path, minutes=6):
    user_scenario(tmp_path, time={"step_limit_min": minutes})
    return tmp_path / "scenario.yaml"


def in_process(spec, scenario_file, seed, trace):
    from sim_node.scenario import load_scenario
    return make_method(spec, load_scenario(path=scenario_file)).run(seed, trace=trace).metrics


CASES = [  # (policy, sample, composed)
    pytest.param("scripted", False, False, id="scripted-processes"),
    pytest.param("scripted", False, True, id="scripted-composed"),
    pytest.param("torchscript", True, False, id="torchscript-sampled-processes"),
    pytest.param("torchscript", False, True, id="torchscript-argmax-composed"),
]


@pytest.mark.parametrize("policy, sample, composed", CASES)
def test_the_graph_reproduces_the_in_process_run(policy, sample, composed, policy_dir, tmp_path, domain_id):
    scenario_file = short_static(tmp_path)
    seed = 4
    spec = "scripted" if policy == "scripted" else f"{'hmappo_sample' if sample else 'hmappo'}={policy_dir}"
    expected = in_process(spec, scenario_file, seed, tmp_path / "in_process.jsonl")
    cfg = GraphConfig(scenario_file=str(scenario_file), seed=seed, composed=composed, sample=sample,
                      policy="scripted" if policy == "scripted" else str(policy_dir), domain_id=domain_id,
                      lockstep_timeout_s=EQUIVALENCE_TIMEOUT_S, trace_file=str(tmp_path / "graph.jsonl"),
                      run_dir=str(tmp_path / "run"))
    result, graph = run_graph(cfg)
    g = result["graph"]
    assert result["metrics"] == expected
    assert first_divergence(tmp_path / "in_process.jsonl", tmp_path / "graph.jsonl") is None
    assert g["lockstep_timeouts"] == g["missed_commands"] == g["rejected_commands"] == 0
    assert g["ticks"] == expected["steps"] == 36 and g["trace_messages_missing"] == 0
    assert g["processes"] == (1 if composed else 15)
    assert firefight(["diff", str(tmp_path / "in_process.jsonl"), str(tmp_path / "graph.jsonl")]) == 0
    lines = [json.loads(x) for x in (tmp_path / "graph.jsonl").read_text().splitlines()]
    kinds = {m["kind"] for line in lines for m in line["messages"] if m["schema"] == "firefight/uav_command"}
    assert len(kinds) >= 2  # the UAVs did more than one thing


def test_watching_a_running_graph(tmp_path, domain_id, capsys):
    """A stock std_msgs/String subscriber at default QoS, in a separate process (as `ros2 topic
    echo` subscribes), hears the assignments and tasks; `firefight echo` shows the latched ones
    and `firefight topics` lists the graph with its publishers and subscribers."""
    heard = tmp_path / "stock.tsv"
    stock = start_stock_subscriber(domain_id, ["/firefight/cca/assignment", "/firefight/uav_3/task"], heard)
    watched = {}

    def watch(graph):  # the episode is over; the agents still run, their last messages latched
        assert firefight(["echo", "/firefight/cca/assignment", "--once", "--domain-id", str(domain_id),
                          "--timeout", "120"]) == 0
        watched["echo"] = capsys.readouterr().out
        assert firefight(["echo", "/firefight/uav_3/task", "--once", "--field", "uav,hotspot",
                          "--domain-id", str(domain_id), "--timeout", "120"]) == 0
        watched["field"] = capsys.readouterr().out
        # `firefight topics` lists what its own participant has discovered within --wait; 15 processes'
        # endpoints can take longer than any fixed window on a loaded machine, so ask again, with a
        # window twice as long each time, until every endpoint asserted below is in (or it times out)
        window = [1.5]

        def discovered():
            assert firefight(["topics", "--domain-id", str(domain_id), "--json", "--wait", str(window[0])]) == 0
            window[0] *= 2
            rows = {r["topic"]: r for r in json.loads(capsys.readouterr().out)}
            need = {("/firefight/uav_3/task", "publishers"): 1, ("/firefight/uav_3/task", "subscribers"): 2,
                    ("/firefight/ba_2/summary", "subscribers"): 1}
            return all(len(rows.get(t, {}).get(k, ())) >= n for (t, k), n in need.items()) and list(rows.values())
        watched["topics"] = wait_for(discovered, 300, "firefight topics to list every endpoint")

    try:
        result, _ = run_graph(GraphConfig(scenario_file=str(short_static(tmp_path)), seed=1, domain_id=domain_id,
                                          lockstep_timeout_s=EQUIVALENCE_TIMEOUT_S), during=watch)
    finally:
        stock.terminate()
        try:  # the stand-in for `ros2 topic echo` is not under test: its DDS teardown once outran 10 s in CI
            stock.wait(10)
        except subprocess.TimeoutExpired:
            stock.kill()
            stock.wait(10)
    rows = [line.split("\t", 1) for line in heard.read_text().splitlines()]
    assignments = [json.loads(d) for t, d in rows if t == "/firefight/cca/assignment"]
    tasks = [json.loads(d) for t, d in rows if t == "/firefight/uav_3/task"]
    # it may match after the first messages went out (it is no node of the topic map the simulator waits for)
    steps = [a["step"] for a in assignments]
    assert len(steps) >= 4 and steps == [0, 6, 12, 18, 24, 30][-len(steps):]
    steps = [t["step"] for t in tasks]
    assert len(steps) >= 12 and steps == list(range(0, 36, 2))[-len(steps):] and all(t["uav"] == 3 for t in tasks)
    assert all(a["schema"] == "firefight/cca_assignment" for a in assignments)
    echoed = json.loads(watched["echo"].split("\n---")[0])
    assert echoed["schema"] == "firefight/cca_assignment" and echoed["step"] == 30
    assert json.loads(watched["field"].split("\n---")[0]) == {"uav": 3, "hotspot": tasks[-1]["hotspot"]}
    by_topic = {r["topic"]: r for r in watched["topics"]}
    assert by_topic["/firefight/uav_3/task"]["publishers"] == ["/firefight/ba_0"]  # UAVs 0-3 are base 0's
    assert by_topic["/firefight/uav_3/task"]["subscribers"] == ["/firefight/uav_3", "/stock_echo"]
    assert by_topic["/firefight/ba_2/summary"]["subscribers"] == ["/firefight/cca"]
    assert result["graph"]["lockstep_timeouts"] == 0


def test_real_time_mode_steps_on_the_wall_clock(tmp_path, domain_id):
    """Real time x 50: one 10 s step every 0.2 s of wall time, with whatever commands are in by
    then (a late one is a miss, counted; no lockstep timeouts in this mode). The episode never runs
    faster than the factor (a lower bound no load can break); how little slower it runs is a
    timing, measured by `bench/bench_time_bounds.py --only realtime` (its upper bound)."""
    scenario_file = short_static(tmp_path, minutes=3)
    result, _ = run_graph(GraphConfig(scenario_file=str(scenario_file), seed=2, composed=True, mode="realtime",
                                      realtime_factor=50.0, domain_id=domain_id))
    g, m = result["graph"], result["metrics"]
    assert g["mode"] == "realtime" and m["steps"] == 18 and g["lockstep_timeouts"] == 0
    assert 17 * 0.2 * 0.95 <= g["episode_wall_s"]
    late_steps = 18 - g["ticks"]  # steps that went ahead without every command: each a miss per late UAV
    assert late_steps <= g["missed_commands"] <= 10 * late_steps
    if g["missed_commands"] == 0:  # every command in time: the lockstep episode
        from sim_node.scenario import load_scenario
        assert m == make_method("scripted", load_scenario(path=scenario_file)).run(2).metrics
