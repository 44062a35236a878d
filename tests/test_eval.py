"""`firefight eval`: rows equal `firefight sim --json`, the table, reproducibility, failed rows."""

import json

import pytest

from firefight.evaluation.harness import evaluate, parse_seeds, read_rows
from firefight.evaluation import methods as registry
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

    monkeypatch.setitem(registry.METHODS, "broken", registry.Method(make))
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
    with pytest.raises(registry.BadMethodValue, match="method 'greedy' takes no argument"):
        evaluate(["reference", "greedy=fast"], [0], suite="static", workers=1, progress=False)


def test_plot_draws_the_figures_from_eval_folders(tmp_path, monkeypatch):
    import matplotlib.image as mpimg
    import numpy as np

    import firefight.evaluation.plots as plots

    methods = ["greedy", "scripted"]
    rows = {}
    for suite in ("static", "dynamic-low", "scale-small"):
        assert main(["eval", "--suite", suite, "--methods", ",".join(methods), "--runs", "3",  # median != mean
                     "--out", str(tmp_path / suite), "--quiet", "--workers", "1"]) == 0
        rows[suite] = read_rows(tmp_path / suite / "rows.csv")
        assert [r["status"] for r in rows[suite]] == ["ok"] * 6
    lat = {"scale": [{"method": "greedy", "suite": "scale-small", "single_decision_ms": 0.05, "paper_ms": 0.05}],
           "replanning": [{"method": "greedy", "suite": "dynamic-low", "replan_ms": [0.04, 0.06]}]}
    (tmp_path / "latency.json").write_text(json.dumps(lat))
    figs = {}
    draw = plots.plot_all
    monkeypatch.setattr(plots, "plot_all", lambda root: draw(root, figures=figs))
    assert main(["plot", str(tmp_path)]) == 0
    sizes = {"fig5_cost": (550, 990), "fig10_radar": (770, 770), "fig7_dynamic": (550, 990),
             "fig9_scale": (550, 990), "fig8_latency": (550, 990), "fig6_replanning": (550, 990)}  # inches x 110 dpi
    assert sorted(figs) == sorted(f"{n}.png" for n in sizes)
    for name, (h, w) in sizes.items():
        img = mpimg.imread(tmp_path / f"{name}.png")
        assert img.shape == (h, w, 4), name
        assert img[..., :3].std() > 0.02 and len(np.unique(img[::2, ::2, :3].reshape(-1, 3), axis=0)) > 20, name

    def stat(suite, m, key, how):
        return how([r[key] for r in rows[suite] if r["method"] == m])

    def bars(ax):  # every bar's height, method by method (one bar container per method)
        assert [c.get_label() for c in ax.containers] == methods
        return [p.get_height() for c in ax.containers for p in c]

    def ticks(ax):
        return [t.get_text() for t in ax.get_xticklabels()]

    # Fig. 5: the weighted J terms per method, medians over the static seeds
    ax = figs["fig5_cost.png"].axes[0]
    assert ax.get_title().startswith("Cost decomposition") and ax.get_yscale() == "log"
    assert ticks(ax) == ["0.4 J_time", "0.4 J_fire", "0.2 J_cost"]
    terms = (("J_time", .4), ("J_fire", .4), ("J_cost", .2))
    assert bars(ax) == pytest.approx([w * stat("static", m, k, np.median) for m in methods for k, w in terms])
    assert [t.get_text() for t in ax.get_legend().get_texts()] == methods
    # Figs. 7 and 9: mean containment, one group per suite present
    for name, suite, group in (("fig7_dynamic.png", "dynamic-low", "low"), ("fig9_scale.png", "scale-small", "small")):
        ax = figs[name].axes[0]
        assert ticks(ax) == [group] and ax.get_ylabel() == "mean containment (%)"
        assert bars(ax) == pytest.approx([stat(suite, m, "containment_pct", np.mean) for m in methods])
    # Fig. 10: one closed polygon per method, each spoke scaled by its largest value
    ax = figs["fig10_radar.png"].axes[0]
    assert ax.name == "polar" and [ln.get_label() for ln in ax.lines] == methods
    keys = (("mission_time_min", np.mean), ("burned_area_km2", np.mean), ("idle_ratio", np.mean), ("J", np.median))
    raw = np.array([[stat("static", m, k, how) for k, how in keys] for m in methods])
    top = raw.max(axis=0)
    top[top == 0] = 1.0
    for ln, r in zip(ax.lines, raw / top):
        np.testing.assert_allclose(ln.get_ydata(), np.r_[r, r[:1]])
    assert ticks(ax)[0].startswith("completion time (min)\nmax ")
    # Fig. 8: measured and paper latency at the scale given
    ax = figs["fig8_latency.png"].axes[0]
    assert [(ln.get_label(), list(ln.get_xdata()), list(ln.get_ydata())) for ln in ax.lines] == \
        [("greedy", [0], [0.05]), ("greedy, paper", [0], [0.05])]
    assert ax.get_yscale() == "log" and ticks(ax) == ["small", "medium", "large"]
    # Fig. 6: one box per (method, suite) with replanning times; its median line at the median
    ax = figs["fig6_replanning.png"].axes[0]
    assert ticks(ax) == ["greedy\nlow"] and ax.get_title() == "Replanning computation time (cf. Fig. 6)"
    assert any(list(ln.get_ydata()) == pytest.approx([0.05, 0.05]) for ln in ax.lines)
    assert (tmp_path / "summary.md").read_text().count("| greedy |") == 3
    assert main(["plot", str(tmp_path / "nowhere")]) == 2
