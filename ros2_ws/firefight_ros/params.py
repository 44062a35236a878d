"""Parameters every firefight node declares up front, read-only, checked with a clear error.

A bad parameter stops the node at start with `ParameterError` naming the parameter and what is
allowed (never later, mid-episode); `firefight_ros.run.run_node` prints it and exits with status 2.
"""

from __future__ import annotations

from pathlib import Path

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

from firefight.levels.config import DEFAULT as DEFAULT_LEVELS
from firefight.levels.config import LevelsError, check_fits, load_levels
from sim_node.scenario import SUITES, ScenarioError, load_scenario


class ParameterError(ValueError):
    """A node parameter that cannot be used; the message names it."""


def declare(node, name: str, default, description: str):
    """Declare one read-only parameter (it is fixed for the node's life) and return its value."""
    try:
        node.declare_parameter(name, default, ParameterDescriptor(description=description, read_only=True))
    except (InvalidParameterTypeException, InvalidParameterValueException) as e:
        raise ParameterError(f"parameter {name}: {e} (expected a {type(default).__name__}: {description})") from None
    return node.get_parameter(name).value


def declare_world(node):
    """`suite`, `scenario_file` and `levels_file`: the scenario and the levels' configuration
    every node of one graph must share. Returns (scenario, levels)."""
    suite = declare(node, "suite", "static", f"the scenario suite, one of {', '.join(SUITES)}")
    scenario_file = declare(node, "scenario_file", "", "a scenario YAML (may `extends:` a suite); "
                                                       "overrides `suite` when set")
    levels_file = declare(node, "levels_file", "", "the levels' configuration (default: the shipped levels.yaml)")
    try:
        scenario = load_scenario(path=scenario_file) if scenario_file else load_scenario(suite)
    except ScenarioError as e:
        raise ParameterError(f"parameter {'scenario_file' if scenario_file else 'suite'}: {e}") from None
    try:
        levels = load_levels(levels_file or DEFAULT_LEVELS)
        check_fits(levels.capacities_for(scenario.name), scenario)
    except (LevelsError, ValueError) as e:
        raise ParameterError(f"parameter levels_file: {e}") from None
    return scenario, levels


def declare_index(node, name: str, count: int, what: str) -> int:
    """An index parameter (`uav_id`, `base_id`) that must name one of `count`."""
    value = declare(node, name, -1, f"{what}, 0..{count - 1}")
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value < count:
        raise ParameterError(f"parameter {name} is {value!r}; this scenario has {count} ({what}): "
                             f"give {name}:=0..{count - 1}")
    return value


def declare_path(node, name: str, description: str) -> str:
    """A file to write ("" for none), whose folder must exist."""
    value = declare(node, name, "", description)
    if value and not Path(value).resolve().parent.is_dir():
        raise ParameterError(f"parameter {name} is {value!r}: folder {Path(value).resolve().parent} does not exist")
    return value
