"""Injections on the ROS 2 graph: the simulator node applies an injections file at its
steps in lockstep, and its services take fires and failures during the run; either way the graph's
episode is the in-process one with the same injections (`firefight sim --inject`): the same
metrics and trajectory hash, and with a trace no divergence. Composed mode (every node in one
process) to keep the run short; the services are the stock rcl_interfaces/srv/SetParameters."""

import threading

import pytest
import yaml

pytest.importorskip("rclpy")

from firefight.evaluation.methods import make_method  # noqa: E402
from firefight.cli import main as firefight  # noqa: E402
from firefight_ros.graph import GraphConfig  # noqa: E402
from rosgraph import EQUIVALENCE_TIMEOUT_S, SpunNode, Watcher, run_graph, wait_for  # noqa: E402
from sim_node.injections import load_injections  # noqa: E402
from sim_node.scenario import load_scenario  # noqa: E402
from sim_node.tracediff import first_divergence  # noqa: E402
from simkit import scenario as user_scenario  # noqa: E402

FIRE = {"fire": {"x_km": 40.0, "y_km": 62.0, "intensity": 3500.0, "priority": 9, "at_step": 31}}
FAILURE = {"failure": {"uav": 0, "repair_steps": 12, "at_step": 20}}


def test_the_graph_applies_an_injections_file_as_firefight_sim_inject(tmp_path, domain_id):
    """Static seed 0 for 6 min (36 steps): a fire above 3000 at step 31 and UAV 0's failure at 20."""
    user_scenario(tmp_path, time={"step_limit_min": 6})
    scenario_file = tmp_path / "scenario.yaml"
    inject = tmp_path / "inject.yaml"
    inject.write_text(yaml.safe_dump([FIRE, FAILURE]))
    sc = load_scenario(path=scenario_file)
    expected = make_method("scripted", sc).run(0, trace=tmp_path / "in_process.jsonl",
                                                injections=load_injections(inject, sc)).metrics
    cfg = GraphConfig(scenario_file=str(scenario_file), seed=0, composed=True, domain_id=domain_id,
                      lockstep_timeout_s=EQUIVALENCE_TIMEOUT_S, trace_file=str(tmp_path / "graph.jsonl"),
                      inject_file=str(inject), run_dir=str(tmp_path / "run"))
    result, _ = run_graph(cfg)
    g = result["graph"]
    assert result["metrics"] == expected
    assert expected["injections"] == {"fire": 1, "failure": 1, "link": 0}
    assert expected["events_by_cause"]["new_hotspot"] == expected["events_by_cause"]["uav_failure"] == 1
    assert first_divergence(tmp_path / "in_process.jsonl", tmp_path / "graph.jsonl") is None
    assert g["lockstep_timeouts"] == g["missed_commands"] == g["rejected_commands"] == 0
    assert g["injections"] == [FIRE, FAILURE]


class Client(SpunNode):
    """The test's own rclpy client of the simulator node's services."""

    def __init__(self, domain_id):
        from firefight_msgs_json.topics import SERVICES
        from firefight_ros.services import SetParameters
        super().__init__(domain_id, "test_injector", start_parameter_services=False)
        self.clients = {k: self.node.create_client(SetParameters, name) for k, name in SERVICES.items()}
        self._spin_start()

    def call(self, kind, fields=None, request=None, timeout_s=300.0):  # a guard: replies come in ms
        from firefight_ros.services import answer, make_request
        client = self.clients[kind]
        assert client.wait_for_service(timeout_sec=timeout_s), f"no {kind} service"
        future = client.call_async(request if request is not None else make_request(fields))
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        assert done.wait(timeout_s), f"{kind}: no reply"
        return answer(future.result())


def test_services_inject_during_the_run_and_the_replay_is_the_same_episode(tmp_path, domain_id, capsys):
    """Requests while the graph runs (static seed 35, which runs to the step limit, so the test's
    client, whose discovery can lag the graph on a loaded machine, finds the services while it
    runs; seed 0 was once over before it did): a fire and a failure for
    the next step are accepted, and a cut of CCA - BA 1, bad ones refused with the reason (state
    unchanged); the sim's result
    lists the injections as applied, and `firefight sim --inject` of that list is the graph's episode."""
    from rcl_interfaces.msg import Parameter, ParameterValue
    from rcl_interfaces.srv import SetParameters
    client = Client(domain_id)
    replies = {}

    def requests():
        replies["fire_cli"] = firefight(["inject", "fire", "--x-km", "40", "--y-km", "62", "--intensity", "3500",
                                         "--priority", "9", "--domain-id", str(domain_id), "--timeout", "300"])
        replies["failure"] = client.call("failure", {"uav": 0, "repair_steps": 12})
        replies["bad_uav"] = client.call("failure", {"uav": 12})
        replies["unknown_field"] = client.call("fire", {"x_km": 1.0, "y_km": 1.0, "intensity": 3500.0, "size": 3})
        replies["array"] = client.call("fire", request=SetParameters.Request(parameters=[
            Parameter(name="x_km", value=ParameterValue(type=8, double_array_value=[1.0, 2.0]))]))
        replies["link"] = client.call("link", {"action": "cut", "base": 1, "peer": "cca"})
        replies["bad_link"] = client.call("link", {"action": "cut", "base": 1, "peer": "uav_0"})
        replies["twice"] = client.call("failure", request=SetParameters.Request(parameters=[
            Parameter(name="uav", value=ParameterValue(type=2, integer_value=1)),
            Parameter(name="uav", value=ParameterValue(type=2, integer_value=2))]))
        replies["wrong_type"] = client.call("fire", {"x_km": "west", "y_km": 1.0, "intensity": 3500.0})
        replies["weak_fire"] = client.call("fire", {"x_km": 40.0, "y_km": 62.0, "intensity": 80.0})
        replies["no_fields"] = client.call("failure", {})
        replies["reset_counts"] = client.call("reset", {"suite": "scale-small", "seed": 3})
        replies["reset_trace"] = client.call("reset", {"seed": 3})

    worker = threading.Thread(target=requests)
    cfg = GraphConfig(suite="static", seed=35, composed=True, domain_id=domain_id,
                      lockstep_timeout_s=EQUIVALENCE_TIMEOUT_S, trace_file=str(tmp_path / "graph.jsonl"),
                      run_dir=str(tmp_path / "run"))
    try:
        worker.start()  # the services exist from the sim node's construction on, before the episode starts
        result, _ = run_graph(cfg)
        worker.join(300)
    finally:
        client.close()
    out = capsys.readouterr().out
    assert replies["fire_cli"] == 0 and "accepted: fire as hotspot 8 at step " in out, out  # the thin client
    assert replies["failure"][0] and replies["failure"][1].startswith("uav_0 fails at step "), replies["failure"]
    assert replies["bad_uav"] == (False, "request.failure: field `uav` is 12, there are 10 UAVs")
    assert not replies["unknown_field"][0] and "size" in replies["unknown_field"][1]
    assert replies["array"] == (False, "fire: field `x_km`: expected a bool, integer, double or string value")
    assert replies["link"][0] and replies["link"][1].startswith("cut base 1 - cca at step "), replies["link"]
    assert replies["bad_link"] == (False, "request.link: field `peer` is 'uav_0', which belongs to base 0, not 1")
    assert replies["twice"] == (False, "failure: field `uav` is given twice")
    assert not replies["wrong_type"][0] and "$.x_km" in replies["wrong_type"][1]
    assert not replies["weak_fire"][0] and "field `intensity` is 80.0" in replies["weak_fire"][1]
    assert not replies["no_fields"][0] and "`uav`" in replies["no_fields"][1]
    assert replies["reset_counts"] == (False, "reset: suite 'scale-small' has 2 bases and 6 UAVs, the running "
                                              "graph 3 and 10")
    assert replies["reset_trace"] == (False, "reset: this node records one episode to trace_file; a reset "
                                             "would mix two")
    applied = result["graph"]["injections"]
    assert [next(iter(i)) for i in applied] == ["fire", "failure", "link"]
    replay = tmp_path / "replay.yaml"
    replay.write_text(yaml.safe_dump(applied))
    sc = load_scenario("static")
    expected = make_method("scripted", sc).run(35, trace=tmp_path / "in_process.jsonl",
                                                injections=load_injections(replay, sc)).metrics
    assert result["metrics"] == expected and expected["arrivals"] == 1 and expected["failures"] == 1
    assert expected["link_fallbacks"]["ba_kept_assignment"] > 0  # the cut took effect on the graph as in-process
    assert first_divergence(tmp_path / "in_process.jsonl", tmp_path / "graph.jsonl") is None
    # the thin client with no graph: no reply, exit status 2
    assert firefight(["inject", "failure", "--uav", "3", "--domain-id", str(domain_id), "--timeout", "2"]) == 2
    assert "no service /firefight/sim/inject_failure" in capsys.readouterr().err


def test_reset_service_restarts_the_graph_on_another_seed(tmp_path, domain_id):
    """A reset to seed 3 while the graph runs seed 35: the graph's episode is then seed 3's, as the
    in-process runner plays it (every agent resets on the new layout)."""
    # seed 35 runs to the step limit (720 steps): time for the test's client, whose discovery can lag
    # the graph's by seconds on a loaded machine, to find the service while the episode runs (a
    # 6-minute limit on seed 0 was over before it did in a CI run)
    user_scenario(tmp_path, time={"step_limit_min": 120})
    scenario_file = tmp_path / "scenario.yaml"
    client = Client(domain_id)
    watch = Watcher(domain_id)  # /clock: the episode has started once it ticks
    replies = []

    def requests():  # a reset before the start is refused; one after it, accepted: no timing between
        replies.append(client.call("reset", {"seed": 3}))
        if not replies[-1][0]:
            wait_for(lambda: watch.step >= 0, 300, "the episode to start (/clock)")
            replies.append(client.call("reset", {"seed": 3}))

    worker = threading.Thread(target=requests)
    cfg = GraphConfig(scenario_file=str(scenario_file), seed=35, composed=True, domain_id=domain_id,
                      lockstep_timeout_s=EQUIVALENCE_TIMEOUT_S, run_dir=str(tmp_path / "run"))
    try:
        worker.start()
        result, _ = run_graph(cfg)
        worker.join(300)
    finally:
        watch.close()
        client.close()
    assert replies[-1] == (True, "reset: episode test/3 started"), replies[-3:]
    assert all(r == (False, "reset: the episode has not started yet; it starts once every node has matched")
               for r in replies[:-1])
    expected = make_method("scripted", load_scenario(path=scenario_file)).run(3).metrics
    assert result["metrics"] == expected and result["metrics"]["seed"] == 3
