"""The wall-clock bounds the tests used to assert, measured here instead (a test asserts behaviour,
a bench measures time; tests/README.md). Each case runs what its test runs, prints the figure, the
bound and the machine's load average, and the exit status is 1 if a figure is outside its bound.

    .venv/bin/python bench/bench_time_bounds.py [--only learning,realtime]

  learning  tests/test_train_learning.py's run (smoke.yaml, 20 updates, one torch thread):
            wall time < 360 s (~1.5 min on an idle machine, up to ~3 under load)
  realtime  tests/test_graph.py::test_real_time_mode_steps_on_the_wall_clock's graph (composed,
            real time x 50, static seed 2 for 3 min: 18 steps of 0.2 s): the episode's wall time
            within [17 x 0.2 x 0.95, 18 x 0.2 + 5] s; the test keeps the lower bound only (pacing:
            never faster than the factor, which load cannot break)

Other jobs on the same cores show in the figures: rerun on an idle machine before calling a figure
a regression.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def learning() -> tuple[float, float, float]:
    import torch

    from firefight.training.config import load_config
    from firefight.training.train import train
    torch.set_num_threads(1)
    cfg = load_config(str(ROOT / "training/configs/smoke.yaml"), torch_threads=1)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = train(cfg, Path(tmp) / "run", quiet=True, stop_after=20)
        wall = time.perf_counter() - t0
    assert result["last"]["update"] == 20
    return wall, 0.0, 360.0


def realtime() -> tuple[float, float, float]:
    from firefight_ros.graph import Graph, GraphConfig
    with tempfile.TemporaryDirectory() as tmp:
        scenario = Path(tmp) / "scenario.yaml"
        scenario.write_text(yaml.safe_dump({"extends": "static", "name": "test", "time": {"step_limit_min": 3}}))
        graph = Graph(GraphConfig(scenario_file=str(scenario), seed=2, composed=True, mode="realtime",
                                  realtime_factor=50.0, run_dir=str(Path(tmp) / "run")))
        graph.start()
        try:
            result = graph.wait(300)
        finally:
            graph.stop()
    g = result["graph"]
    assert result["metrics"]["steps"] == 18 and g["mode"] == "realtime"
    return g["episode_wall_s"], 17 * 0.2 * 0.95, 18 * 0.2 + 5.0


CASES = {"learning": learning, "realtime": realtime}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--only", default=",".join(CASES), help=f"comma-separated, of {', '.join(CASES)}")
    args = p.parse_args(argv)
    names = args.only.split(",")
    unknown = [n for n in names if n not in CASES]
    if unknown:
        p.error(f"--only: unknown case(s) {', '.join(unknown)}; expected {', '.join(CASES)}")
    os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
    outside = 0
    for name in names:
        load0 = os.getloadavg()[0]
        wall, low, high = CASES[name]()
        ok = low <= wall <= high
        outside += not ok
        print(f"{name}: {wall:.1f} s, bound [{low:.2f}, {high:.1f}] s: {'within' if ok else 'OUTSIDE'} "
              f"(load average {load0:.1f} -> {os.getloadavg()[0]:.1f})", flush=True)
    return 1 if outside else 0


if __name__ == "__main__":
    sys.exit(main())
