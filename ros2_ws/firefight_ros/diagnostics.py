"""Each node's health on /diagnostics: a `diagnostic_msgs/DiagnosticArray` with one status, once a
second of wall time (what `diagnostic_updater` does; rqt_robot_monitor and diagnostic_aggregator
read it). The status is named `firefight/<agent>`; its values say what the node runs and how its
episode goes (docs/interfaces.md, 'Watching the graph'):

- every agent node: `policy`, `policy_loaded` (a node whose policy does not load does not start),
  `decision` (argmax or sampled), `episode`, `step`, `last_decision_step`, `fallbacks` (decisions
  this episode without an input that did not come: firefight/runtime/links.py), `messages_malformed`,
  `messages_refused`, `messages_cut` (dropped by a cut link), `peers_lost` (by liveliness),
  `callback_errors`; level WARN while its latest decision was a fallback or a peer is lost, ERROR
  after a callback failed since the last report;
- the simulator: `episode`, `step`, `mode`, `lockstep_timeouts`, `missed_commands`,
  `rejected_commands`, `malformed_commands`, `links_cut`, `link_fallbacks`; WARN when the latest
  step timed out.
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from firefight_msgs_json.topics import Qos

DIAGNOSTICS = "/diagnostics"
DIAGNOSTICS_QOS = Qos(True, False, 10, "the standard diagnostics topic, as diagnostic_updater publishes it")
PERIOD_S = 1.0
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def status_array(stamp, agent: str, level: bytes, message: str, values: dict) -> DiagnosticArray:
    status = DiagnosticStatus(level=level, name=f"firefight/{agent}", message=message, hardware_id=agent,
                              values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
    out = DiagnosticArray(status=[status])
    out.header.stamp = stamp
    return out
