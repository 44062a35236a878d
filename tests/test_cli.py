"""`firefight sim` on every suite: metrics JSON, trace, render, and clear errors on bad input."""

import json

import pytest

from firefight.cli import main
from sim_node.scenario import SUITES

UNIT_KEYS = ["mission_time_min", "response_time_min", "burned_area_km2", "J", "J_time", "J_fire",
             "J_cost", "containment_pct", "idle_ratio", "effective_drops", "water_dropped_t",
             "fuel_t", "safety_violations", "separation_violations", "nofly_violations",
             "refused_commands"]


@pytest.mark.parametrize("suite", SUITES)
def test_sim_runs_every_suite(tmp_path, suite, capsys):
    out, trace = tmp_path / "m.json", tmp_path / "t.jsonl"
    assert main(["sim", "--suite", suite, "--seed", "1", "--json", str(out), "--trace", str(trace)]) == 0
    m = json.loads(out.read_text())
    assert all(k in m for k in UNIT_KEYS)
    assert m["suite"] == suite and m["seed"] == 1 and m["method"] == "reference"
    lines = trace.read_text().splitlines()
    assert len(lines) == m["steps"] + 1  # the layout, then one line per step
    first, last = json.loads(lines[0]), json.loads(lines[-1])
    assert first["kind"] == "layout" and last["step"] == m["steps"]
    assert m["nofly_violations"] == 0  # the reference flies planned
    assert "mission_time_min" in capsys.readouterr().out


def test_render_writes_the_map_and_the_chosen_steps(tmp_path):
    png = tmp_path / "map.png"
    assert main(["sim", "--suite", "static", "--seed", "0", "--render", str(png),
                 "--render-steps", "10,60"]) == 0
    for p in (png, tmp_path / "map_t0010.png", tmp_path / "map_t0060.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 20_000


def test_bad_scenario_file_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("extends: static\nuav:\n  cruise_speed_kmh: -5\n")
    assert main(["sim", "--scenario", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "uav.cruise_speed_kmh" in err and "> 0" in err


def test_unknown_method_is_a_clear_error(capsys):
    assert main(["sim", "--method", "nope"]) == 2
    assert "unknown method 'nope'" in capsys.readouterr().err


@pytest.mark.parametrize("argv, expected", [
    (["sim", "--seed", "-3"], "a seed is a non-negative integer"),
    (["sim", "--render-steps", "1,x"], "expected steps like 62,118"),
    (["sim", "--suite", "static-2"], "invalid choice"),
])
def test_bad_arguments_are_clear_errors(argv, expected, capsys):
    with pytest.raises(SystemExit) as err:
        main(argv)
    assert err.value.code == 2 and expected in capsys.readouterr().err
