"""The simulator node's services on a stock type, `rcl_interfaces/srv/SetParameters` (it ships with
rclpy, so nothing has to be built): a request is one parameter per field, named as in an injections
file (sim_node/injections.py) and typed (double, integer, string, bool); the reply is one
SetParametersResult, `successful` = accepted and `reason` = the message.

    ros2 service call /firefight/sim/inject_fire rcl_interfaces/srv/SetParameters \\
      "{parameters: [{name: x_km, value: {type: 3, double_value: 40.0}}, ...]}"
"""

from __future__ import annotations

from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter, parameter_value_to_python


class RequestError(ValueError):
    """A request that is not a set of named scalar fields."""


def request_fields(request: SetParameters.Request) -> dict:
    fields = {}
    for p in request.parameters:
        if p.name in fields:
            raise RequestError(f"field `{p.name}` is given twice")
        value = parameter_value_to_python(p.value)
        if value is None or isinstance(value, (list, bytes)):
            raise RequestError(f"field `{p.name}`: expected a bool, integer, double or string value")
        fields[p.name] = value
    return fields


def reply(response: SetParameters.Response, accepted: bool, message: str) -> SetParameters.Response:
    response.results = [SetParametersResult(successful=accepted, reason=message)]
    return response


def make_request(fields: dict) -> SetParameters.Request:
    """The request a client sends for these fields (None values are left out)."""
    return SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                             for k, v in fields.items() if v is not None])


def answer(response: SetParameters.Response) -> tuple[bool, str]:
    if len(response.results) != 1:
        return False, f"the reply has {len(response.results)} results, expected 1"
    return response.results[0].successful, response.results[0].reason
