"""`firefight sim` on every suite: metrics JSON, trace, render, and clear errors on bad input."""

import json

import pytest

from firefight.cli import main
from sim_node.scenario import SUITES

UNIT_KEYS = ["mission_time_min", "response_time_min", "burned_area_km2", "J", "J_time", "J_fire",
             "J_cost", "containment_pct", "idle_ratio", "effective_drops", "water_dropped_t",
             "fuel_t", "separation_conflicts", "separation_exposure_s", "separation_min_km", "nofly_entries",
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
    assert m["nofly_entries"] == 0  # the reference flies planned
    assert "mission_time_min" in capsys.readouterr().out


def test_render_writes_the_map_and_the_chosen_steps(tmp_path, monkeypatch):
    import matplotlib.image as mpimg
    import numpy as np

    import sim_node.render as render

    figures = []
    draw = render.render_episode
    monkeypatch.setattr(render, "render_episode", lambda *a, **k: draw(*a, figures=figures, **k))
    png, trace, js = tmp_path / "map.png", tmp_path / "t.jsonl", tmp_path / "m.json"
    assert main(["sim", "--suite", "static", "--seed", "0", "--render", str(png), "--render-steps", "10,60",
                 "--trace", str(trace), "--json", str(js)]) == 0
    m = json.loads(js.read_text())
    lines = [json.loads(x) for x in trace.read_text().splitlines()]
    layout, steps = lines[0], lines[1:]
    T = m["steps"]
    frames = [(png, T), (tmp_path / "map_t0010.png", 10), (tmp_path / "map_t0060.png", 60)]
    assert len(figures) == len(frames)
    for (p, s), fig in zip(frames, figures):
        img = mpimg.imread(p)
        assert img.shape == (825, 1540, 4)  # 14 x 7.5 in at 110 dpi
        assert img[..., :3].std() > 0.05 and len(np.unique(img[::4, ::4, :3].reshape(-1, 3), axis=0)) > 50
        title = fig._suptitle.get_text()
        assert f"static | seed 0 | reference | t = {s * 10 / 60:.1f} min (step {s}/{T})" in title
        ax, zoom, time_ax = fig.axes[:3]
        assert ax.get_xlabel() == "x [km]" and ax.get_ylabel() == "y [km]"
        assert ax.get_xlim() == pytest.approx((-2.0, 102.0))  # the whole 100 km map
        assert zoom.get_title() == "fire zoom (intensity labels)"
        # UAV markers where the trace puts the UAVs at step s (step 0: at their bases)
        uavs = [c for c in ax.collections if c.get_zorder() == 7][0].get_offsets()
        want = (np.column_stack([steps[s - 1]["uav_x"], steps[s - 1]["uav_y"]]) if s else
                np.array(layout["bases"])[layout["uav_home"]])
        np.testing.assert_allclose(uavs, want, atol=1e-9)
        # one drop star per drop so far
        drops = sum(d >= 0 for st in steps[:s] for d in st["drops"])
        stars = [c for c in ax.collections if c.get_zorder() == 5]
        assert (len(stars[0].get_offsets()) if stars else 0) == drops
        assert f"drops {drops} |" in title
        # the time panel: aggregate intensity of every step, as the trace has it, and a marker at s
        t_min, agg = time_ax.lines[0].get_data()
        assert len(agg) == T + 1
        np.testing.assert_allclose(agg[1:], [sum(st["intensity"]) for st in steps], rtol=1e-9)
        np.testing.assert_allclose(t_min, np.arange(T + 1) * 10 / 60)
        markers = [ln for ln in time_ax.lines[1:] if ln.get_linestyle() == "--"]
        assert (s != T) == bool(markers) and all(ln.get_xdata()[0] == pytest.approx(s / 6) for ln in markers)
    # the final frame: every hotspot out (the run finished), drawn as an x
    assert not m["timed_out"]
    out = [c for c in figures[0].axes[0].collections if c.get_zorder() == 6]
    assert [len(c.get_offsets()) for c in out] == [0, len(layout["hotspots"])]
    assert m["drops"] == sum(d >= 0 for st in steps for d in st["drops"])


def test_bad_scenario_file_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("extends: static\nuav:\n  cruise_speed_kmh: -5\n")
    assert main(["sim", "--scenario", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "uav.cruise_speed_kmh" in err and "> 0" in err


def test_unknown_method_is_a_clear_error(capsys):
    assert main(["sim", "--method", "nope"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("firefight sim: unknown method 'nope'; known: reference, greedy,") and err.count("\n") == 1


@pytest.mark.parametrize("command", ["sim", "eval"])
@pytest.mark.parametrize("spec", ["greedy=3", "scripted=", "reference=out/model"])
def test_a_value_for_a_method_that_takes_none_is_a_clear_error(tmp_path, command, spec, capsys):
    argv = (["sim", "--method", spec] if command == "sim" else
            ["eval", "--methods", f"reference,{spec}", "--runs", "1", "--out", str(tmp_path / "ev"), "--quiet"])
    assert main(argv) == 2
    err = capsys.readouterr().err
    name = spec.split("=")[0]
    assert err == f"firefight {command}: method {name!r} takes no argument, got {spec!r}; write just {name!r}\n"
    assert not (tmp_path / "ev").exists()  # refused before anything ran


def test_a_method_can_declare_a_value(monkeypatch):
    """A method that needs a value (a learned policy, `hmappo=DIR`) names it in its entry."""
    from firefight.evaluation import methods as registry

    seen = []
    monkeypatch.setitem(registry.METHODS, "needs_dir", registry.Method(
        lambda scenario, value: seen.append((scenario, value)) or "built", value="DIR"))
    assert registry.make_method("needs_dir=out/model", "SC") == "built" and seen == [("SC", "out/model")]
    assert registry.parse_method("greedy") == ("greedy", None)
    assert "needs_dir=DIR" in registry.known_methods()
    for spec in ("needs_dir", "needs_dir="):
        with pytest.raises(registry.BadMethodValue, match=r"method 'needs_dir' needs an argument: needs_dir=DIR"):
            registry.parse_method(spec)
    assert registry.parse_method("hmappo=out/model") == ("hmappo", "out/model")
    assert "hmappo=DIR" in registry.known_methods()
    with pytest.raises(registry.BadMethodValue, match=r"method 'hmappo' needs an argument: hmappo=DIR"):
        registry.parse_method("hmappo")


def test_spaces_refuses_an_unknown_suite(capsys):
    with pytest.raises(SystemExit) as err:
        main(["spaces", "--suite", "bogus"])
    out = capsys.readouterr()
    assert err.value.code == 2 and "invalid choice: 'bogus'" in out.err and "scale-large" in out.err
    assert out.out == ""  # no sizes printed
    assert main(["spaces", "--suite", "scale-large", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["suite"] == "scale-large"


def test_no_package_imports_the_command_line():
    """The command line is the top of the import graph: no module of the project (tests/test_layers.py
    checks the layers) nor any benchmark imports `firefight.cli`."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    offenders = []
    for path in sorted(p for p in root.rglob("*.py") if not {".venv", "tests"} & set(p.parts)):
        rel = path.relative_to(root)
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] + [f"{node.module}.{a.name}" for a in node.names]
                     if isinstance(node, ast.ImportFrom) and node.level == 0 else [])
            offenders += [f"{rel}:{node.lineno} {n}" for n in names if n == "firefight.cli"]
    assert not offenders


def test_train_export_and_launch_are_the_scripts_own_programs(capsys):
    """`firefight train|export|launch ARGS` run training/train.py, training/export.py and
    ros2_ws/launch.py with ARGS: their own options and usage errors."""
    for name, prog in (("train", "training/train.py"), ("export", "training/export.py"), ("launch", "ros2_ws/launch.py")):
        with pytest.raises(SystemExit) as err:
            main([name, "--no-such-option"])
        assert err.value.code == 2 and f"usage: {prog}" in capsys.readouterr().err


@pytest.mark.parametrize("argv, expected", [
    (["sim", "--seed", "-3"], "a seed is a non-negative integer"),
    (["sim", "--render-steps", "1,x"], "expected steps like 62,118"),
    (["sim", "--suite", "static-2"], "invalid choice"),
])
def test_bad_arguments_are_clear_errors(argv, expected, capsys):
    with pytest.raises(SystemExit) as err:
        main(argv)
    assert err.value.code == 2 and expected in capsys.readouterr().err
