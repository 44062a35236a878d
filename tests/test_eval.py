"""`firefight eval`: rows equal `firefight sim --json`, the table, reproducibility, failed rows."""

import json

import pytest

from evaluation.harness import evaluate, parse_seeds, read_rows
from firefight import methods as registry
from firefight.cli import main


def test_eval_rows_equal_sim_json_metric_for_metric(tmp_path):
    out = tmp_path / "ev"
    assert main(["eval", "--suite", "dynamic-low", "--methods", "reference,scripted", "--runs", "2",
                 "--out", str(out), "--quiet", "--workers", "2"]) == 0
    rows = read_rows(out / "rows.csv")
    assert [(r["method"], r["seed"]) for r in rows] == [("reference", 0), ("reference", 1), ("scripted", 0), ("scripted", 1)]
    for r in rows:
        js = tmp_path / f"{r['method']}_{r['seed']}.json"
        assert main(["sim", "--suite", "dynamic-low", "--method", r["method"], "--seed", str(r["seed"]),
                     "--json", str(js)]) == 0
        sim = json.loads(js.read_text())
        for key, value in sim.items():
            assert r[key] == value, (r["method"], r["seed"], key)
        assert r["status"] == "ok" and r["suite"] == "dynamic-low" and r["wall_s"] > 0
    table = (out / "table.md").read_text()
    assert "| metric | reference | scripted |" in table and "Comprehensive cost J" in table
    assert "±" in table and "[" in table


def test_same_seed_same_row_twice():
    a = evaluate(["scripted"], [3], suite="static", workers=1, progress=False)
    b = evaluate(["scripted"], [3], suite="static", workers=1, progress=False)
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in (a[0], b[0])]
    assert strip[0] == strip[1] and a[0]["trajectory_sha256"] == b[0]["trajectory_sha256"]


def test_a_failing_method_gives_a_failed_row_not_a_crash(monkeypatch):
    class Broken:
        name, flight_mode = "broken", "planned"

        def run(self, seed, trace=None, record=False):
            if seed == 1:
                raise RuntimeError("planner diverged")
            return registry.make_method("reference", self.scenario).run(seed)

    def make(scenario):
        b = Broken()
        b.scenario = scenario
        return b

    monkeypatch.setitem(registry.METHODS, "broken", make)
    rows = evaluate(["broken"], [0, 1, 2], suite="static", workers=1, progress=False)
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    assert "RuntimeError: planner diverged" in rows[1]["error"]
    assert rows[0]["mission_time_min"] > 0


@pytest.mark.parametrize("kw, expected", [
    (dict(runs=3), [0, 1, 2]),
    (dict(seeds="1000-1003,7"), [1000, 1001, 1002, 1003, 7]),
])
def test_seed_selection(kw, expected):
    full = dict(runs=None, seeds=None, seeds_file=None)
    full.update(kw)
    assert parse_seeds(**full) == expected


def test_seed_errors(tmp_path):
    f = tmp_path / "seeds.txt"
    f.write_text("5\n6\nseven\n")
    with pytest.raises(ValueError, match="line 3: 'seven'"):
        parse_seeds(None, None, str(f))
    with pytest.raises(ValueError, match="not a range"):
        parse_seeds(None, "9-3", None)
    assert main(["eval", "--methods", "nope", "--runs", "1", "--out", str(tmp_path)]) == 2


def test_plot_draws_the_figures_from_eval_folders(tmp_path):
    for suite in ("static", "dynamic-low", "scale-small"):
        assert main(["eval", "--suite", suite, "--methods", "greedy,scripted", "--runs", "2",
                     "--out", str(tmp_path / suite), "--quiet", "--workers", "1"]) == 0
    lat = {"scale": [{"method": "greedy", "suite": "scale-small", "single_decision_ms": 0.05, "paper_ms": 0.05}],
           "replanning": [{"method": "greedy", "suite": "dynamic-low", "replan_ms": [0.04, 0.06]}]}
    (tmp_path / "latency.json").write_text(json.dumps(lat))
    assert main(["plot", str(tmp_path)]) == 0
    for name in ("fig5_cost", "fig10_radar", "fig7_dynamic", "fig9_scale", "fig8_latency", "fig6_replanning"):
        png = tmp_path / f"{name}.png"
        assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_size > 10_000, name
    assert main(["plot", str(tmp_path / "nowhere")]) == 2
