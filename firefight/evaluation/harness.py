"""`firefight eval`: every method on the same seeded instances, in parallel over the cores.

Each (method, seed) pair is one episode run exactly as `firefight sim --method M --seed S` runs it,
so a row equals that command's JSON metric for metric (plus method, seed, suite, flight mode, wall
time, status). A method that raises on a seed gives a row with status `failed` and the error, and
the run goes on. Rows come back sorted by method then seed, whatever order the workers finish in.
"""

from __future__ import annotations

import csv
import json
import os
import time
import traceback
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from tqdm import tqdm

from firefight.evaluation.methods import make_method, parse_method
from sim_node.injections import load_injections
from sim_node.scenario import load_scenario

# columns first in rows.csv; every metric key follows in its `firefight sim --json` order
ID_COLUMNS = ["method", "seed", "suite", "flight_mode", "status", "error", "wall_s"]

_cache: dict = {}  # per worker process: (scenario spec, method) -> method object


def _scenario(spec: tuple[str | None, str | None]):
    suite, path = spec
    return load_scenario(path=path) if path else load_scenario(suite)


def run_one(task: tuple) -> dict:
    """One episode; never raises (a failure becomes a row)."""
    spec, method_name, seed, *rest = task
    injections_path = rest[0] if rest else None  # firefight eval --inject
    row = {"method": method_name, "seed": seed, "suite": spec[0] or spec[1], "status": "ok", "error": ""}
    t0 = time.perf_counter()
    try:
        key = (spec, method_name)
        if key not in _cache:
            _cache[key] = make_method(method_name, _scenario(spec))
        method = _cache[key]
        if injections_path:
            metrics = method.run(seed, injections=load_injections(injections_path, _scenario(spec))).metrics
        else:
            metrics = method.run(seed).metrics
        row.update(metrics)
        row["method"] = method_name
    except Exception as e:  # a method's crash on one seed must not end the evaluation
        row["status"] = "failed"
        row["error"] = f"{type(e).__name__}: {e} | " + traceback.format_exc(limit=3).replace("\n", " ")
    row["wall_s"] = time.perf_counter() - t0
    return row


def evaluate(methods: list[str], seeds: list[int], *, suite: str | None = None, scenario_path: str | None = None,
             workers: int | None = None, progress: bool = True, injections_path: str | None = None) -> list[dict]:
    for m in methods:
        parse_method(m)  # a bad method spec fails here, once, with its clear error (MethodError)
    spec = (suite, scenario_path)
    _scenario(spec)  # a broken scenario fails here, once, with its clear error
    tasks = [(spec, m, s, injections_path) for m in methods for s in seeds]
    workers = workers or os.cpu_count() or 1
    bar = tqdm(total=len(tasks), desc="firefight eval", unit="episode", disable=not progress)
    rows = []
    if workers == 1:
        for task in tasks:
            rows.append(run_one(task))
            bar.update()
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for row in pool.map(run_one, tasks, chunksize=1):
                rows.append(row)
                bar.update()
    bar.close()
    order = {m: i for i, m in enumerate(methods)}
    return sorted(rows, key=lambda r: (order[r["method"]], r["seed"]))


def write_rows(rows: list[dict], path: Path) -> None:
    keys = list(ID_COLUMNS)
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: json.dumps(v) if isinstance(v, (dict, list, bool)) or v is None else v
                        for k, v in r.items()})


def read_rows(path: Path) -> list[dict]:
    """rows.csv back into dicts with numbers and JSON fields restored."""
    out = []
    with open(path) as f:
        for r in csv.DictReader(f):
            row = {}
            for k, v in r.items():
                row[k] = _parse(v)
            out.append(row)
    return out


def _parse(v: str):
    if v == "":
        return v
    try:
        return json.loads(v)
    except json.JSONDecodeError:
        return v


def parse_seeds(runs: int | None, seeds: str | None, seeds_file: str | None) -> list[int]:
    """`--runs N` = 0..N-1; `--seeds A-B` or `A,B,C`; `--seeds-file F` one integer per line."""
    given = [x is not None for x in (runs, seeds, seeds_file)]
    if sum(given) != 1:
        raise ValueError("give exactly one of --runs, --seeds, --seeds-file")
    if runs is not None:
        if runs < 1:
            raise ValueError(f"--runs must be >= 1, got {runs}")
        return list(range(runs))
    if seeds is not None:
        out = []
        for part in seeds.split(","):
            part = part.strip()
            if "-" in part:
                a, b = part.split("-", 1)
                if not (a.isdigit() and b.isdigit()) or int(a) > int(b):
                    raise ValueError(f"--seeds: {part!r} is not a range like 1000-1049")
                out += range(int(a), int(b) + 1)
            elif part.isdigit():
                out.append(int(part))
            else:
                raise ValueError(f"--seeds: {part!r} is not a non-negative integer")
        return out
    out = []
    for n, line in enumerate(Path(seeds_file).read_text().splitlines(), 1):
        line = line.strip()
        if not line:
            continue
        if not line.isdigit():
            raise ValueError(f"{seeds_file}: line {n}: {line!r} is not a non-negative integer")
        out.append(int(line))
    return out
