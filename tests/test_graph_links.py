"""Cut links on the ROS 2 graph (paper §4.2): the receivers' transport filter (firefight/runtime/links.py)
drops what a cut link carries, the agents fall back to the last valid command, lockstep stops
waiting on the cut link, and the episode is the in-process bus's with the same cuts, step for
step: the same metrics (link_fallbacks included), the same trace (dropped messages included), no
lockstep timeout, and every fallback in the nodes' logs and their /diagnostics. One process per
node: the real transport. A watcher also sees the simulator's RViz markers, and bad messages sent
to a UAV, a base and the CCA node once the episode is over are logged and dropped, the nodes alive."""

import json

import pytest
import yaml

pytest.importorskip("rclpy")

from firefight.evaluation.methods import make_method  # noqa: E402
from firefight_ros.graph import GraphConfig  # noqa: E402
from firefight_msgs_json import VERSION  # noqa: E402
from rosgraph import EQUIVALENCE_TIMEOUT_S, SpunNode, run_graph, wait_for  # noqa: E402
from sim_node.injections import load_injections, uav_base  # noqa: E402
from sim_node.scenario import load_scenario  # noqa: E402
from sim_node.tracediff import first_divergence  # noqa: E402
from simkit import scenario as user_scenario  # noqa: E402


ENVELOPE = {"version": VERSION, "boot_id": 10**18, "seq": 1, "step": 3}
BAD = {"/firefight/uav_2/task": '{"schema": "firefight/ba_task", "version"',
       "/firefight/cca/assignment": json.dumps({**ENVELOPE, "schema": "firefight/cca_assignment", "sender": "cca",
                                                "version": 1, "episode_id": "x", "hotspot_id": [], "base": []}),
       "/firefight/ba_0/summary": json.dumps({**ENVELOPE, "schema": "firefight/ba_summary", "sender": "ba_0"})}


def link(action, base, peer, at_step):
    return {"link": {"action": action, "base": base, "peer": peer, "at_step": at_step}}


class Monitor(SpunNode):
    """What rqt_robot_monitor and RViz would show: each node's latest diagnostic status and the
    latest marker array."""

    def __init__(self, domain_id):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from visualization_msgs.msg import MarkerArray
        super().__init__(domain_id, "test_monitor")
        self.status, self.markers = {}, None
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, 50)
        self.node.create_subscription(MarkerArray, "/firefight/markers", lambda m: setattr(self, "markers", m),
                                      QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                                 durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._spin_start()

    def send(self, topic, data):
        from std_msgs.msg import String

        from firefight_msgs_json.topics import TASK_QOS
        from firefight_ros.qos import profile
        pub = self.node.create_publisher(String, topic, profile(TASK_QOS))
        wait_for(lambda: pub.get_subscription_count() > 0, 120, f"the node on {topic} matched")
        pub.publish(String(data=data))

    def on_diagnostics(self, msg):
        for s in msg.status:
            self.status[s.hardware_id] = (s.level, s.message, {kv.key: kv.value for kv in s.values})


def test_a_cut_graph_is_the_cut_bus_step_for_step(tmp_path, domain_id):
    """Static seed 0 for 8 min (48 steps): CCA - BA 1 cut at step 10 and BA 0 - UAV 1 at 12, both
    restored by step 34, so new commands flow again before the end. A short fuel range with the
    low-fuel threshold at 75 % makes UAVs cross it within the episode: low-fuel events (once per
    crossing, tests/test_events.py) and the decisions they trigger are the in-process run's too."""
    user_scenario(tmp_path, time={"step_limit_min": 8}, uav={"fuel_capacity_kg": 1200},
                  events={"low_fuel_ratio": 0.75})
    sc = load_scenario(path=tmp_path / "scenario.yaml")
    assert uav_base(sc, 1) == 0
    items = [link("cut", 1, "cca", 10), link("cut", 0, "uav_1", 12),
             link("restore", 1, "cca", 30), link("restore", 0, "uav_1", 34)]
    inject = tmp_path / "inject.yaml"
    inject.write_text(yaml.safe_dump(items))
    expected = make_method("scripted", sc).run(0, trace=tmp_path / "in_process.jsonl",
                                                injections=load_injections(inject, sc)).metrics
    counts = expected["link_fallbacks"]
    assert expected["events_by_cause"]["low_fuel"] > 0
    assert counts["ba_kept_assignment"] > 0 and counts["cca_kept_summary"] > 0 and counts["uav_kept_task"] > 0
    cfg = GraphConfig(scenario_file=str(tmp_path / "scenario.yaml"), seed=0, domain_id=domain_id,
                      lockstep_timeout_s=EQUIVALENCE_TIMEOUT_S, trace_file=str(tmp_path / "graph.jsonl"),
                      inject_file=str(inject), run_dir=str(tmp_path / "run"))
    monitor = Monitor(cfg.domain_id)
    final, bad_seen = {}, {}

    def until_every_agent_reported(graph):  # the episode is over; the agents still report once a second
        last = str(json.loads(graph.result_file.read_text())["metrics"]["steps"])

        def every_agent_at_the_last_step():
            final.update(monitor.status)
            return all(final.get(n, (0, "", {"step": "-1"}))[2]["step"] == last for n in graph.names[1:])
        wait_for(every_agent_at_the_last_step, 300, "every agent's /diagnostics at the episode's last step")
        # bad input to three kinds of node, each in its own process: logged, dropped, no crash
        for topic, data in BAD.items():
            monitor.send(topic, data)
        wait_for(lambda: all(int(monitor.status[n][2]["messages_malformed"]) >= 1 for n in ("uav_2", "ba_0", "cca")),
                 120, "the bad messages reported on /diagnostics")
        bad_seen.update({n: graph.log_tail(n, 100_000) for n in ("uav_2", "ba_0", "cca")})
        bad_seen["alive"] = graph.alive()

    try:
        result, graph = run_graph(cfg, during=until_every_agent_reported)
    finally:
        monitor.close()
    g = result["graph"]
    assert result["metrics"] == expected
    lines = [yaml.safe_load(x) for x in (tmp_path / "in_process.jsonl").read_text().splitlines()]
    assert all(bool(line["dropped"]) for line in lines if 12 <= line["step"] < 34)  # UAV 1's status each step
    assert not any(line["dropped"] for line in lines if not 10 <= line["step"] < 34)
    assert first_divergence(tmp_path / "in_process.jsonl", tmp_path / "graph.jsonl") is None
    assert g["lockstep_timeouts"] == g["missed_commands"] == 0   # nobody waited on a cut link
    logged = {name: graph.log_tail(name, 10_000).count(f"{name}: fallback at step") for name in graph.names}
    assert logged["ba_1"] == counts["ba_kept_assignment"] and logged["cca"] == counts["cca_kept_summary"]
    assert logged["uav_1"] == counts["uav_kept_task"]
    assert sum(logged.values()) == sum(counts.values())         # every fallback logged, by its agent
    assert all(final[n][2]["step"] == str(result["metrics"]["steps"]) for n in graph.names[1:])
    fallbacks = {n: int(final[n][2]["fallbacks"]) for n in graph.names[1:]}
    assert fallbacks == {n: logged[n] for n in graph.names[1:]}  # ... and reported on /diagnostics
    assert all(final[n][2]["policy_loaded"] == "True" and final[n][2]["policy"] == "scripted" for n in fallbacks)
    assert int(final["uav_1"][2]["messages_cut"]) > 0 and int(final["uav_0"][2]["messages_cut"]) == 0
    assert monitor.markers is not None and {m.ns for m in monitor.markers.markers} >= {"bases", "uavs", "sources"}
    assert set(bad_seen["alive"]) >= set(graph.names[1:])  # no agent node died of it
    assert "uav_2: dropped a message: firefight/ba_task: not valid JSON" in bad_seen["uav_2"]
    assert "ba_0: dropped a message: firefight/cca_assignment: field `$.version` is 1" in bad_seen["ba_0"]
    assert "cca: dropped a message: firefight/ba_summary: Object missing required field" in bad_seen["cca"]
