"""The project's import graph: layers that import downward only, and no cycle between files or
between packages. Every import counts, those inside functions included (a lazy import is still a
dependency). A node file (`<room>/node.py`) is the ROS layer of its room and is checked as a layer
of its own, above the glue it uses (firefight_ros); the composed container loads the nodes by name,
as a ROS component container does, so it depends on none of them."""

from __future__ import annotations

import ast
import re
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# import name -> folder, for every installed package (pyproject.toml)
PACKAGE_DIRS = {"firefight_msgs_json": "firefight_msgs_json", "sim_node": "sim_node", "firefight": "firefight",
                "command_center_node": "command_center_node", "base_node": "base_node", "uav_node": "uav_node",
                "firefight.training": "training", "firefight_ros": "ros2_ws/firefight_ros"}
NODE_FILES = {"sim_node.node", "command_center_node.node", "base_node.node", "uav_node.node"}
# lowest first; a unit may import only units of a lower layer (and itself)
LAYERS = [
    ["firefight_msgs_json", "firefight"],                     # the messages; the namespace (empty)
    ["sim_node"],                                             # the simulator and its host
    ["firefight.levels"],                                     # what every level's agent shares
    ["command_center_node", "base_node", "uav_node"],         # each level: spec, rule, message agent
    ["firefight.policies", "firefight.baselines"],            # policies of the levels; the planners
    ["firefight.runtime"],                                    # the bus, the batched envs, the runner
    ["firefight.training", "firefight.evaluation", "firefight.schemas"],
    ["firefight_ros"],                                        # the graph's rclpy glue
    ["nodes"],                                                # <room>/node.py
    ["firefight.cli"],
]
LAYER_OF = {unit: i for i, units in enumerate(LAYERS) for unit in units}


def modules() -> dict[str, Path]:
    out = {}
    for pkg, folder in PACKAGE_DIRS.items():
        base = ROOT / folder
        for path in base.rglob("*.py"):
            rel = path.relative_to(base).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            name = ".".join([pkg, *parts])
            if pkg == "firefight" and len(parts) and parts[0] == "training":
                continue  # not a folder of firefight/
            out[name] = path
    return out


def unit(mod: str) -> str:
    if mod in NODE_FILES:
        return "nodes"
    parts = mod.split(".")
    if parts[0] == "firefight" and len(parts) > 1:
        return ".".join(parts[:2])
    return parts[0]


def imports(mods: dict[str, Path]) -> dict[str, set[str]]:
    """module -> the project modules it imports (a package's __init__ for `from pkg import name`
    where name is not a module)."""
    edges = defaultdict(set)
    for mod, path in mods.items():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    pkg = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
                    for _ in range(node.level - 1):
                        pkg = pkg.rsplit(".", 1)[0]
                    base = f"{pkg}.{node.module}" if node.module else pkg
                else:
                    base = node.module
                targets = [f"{base}.{a.name}" for a in node.names] + [base]
            else:
                continue
            for t in targets:
                while t and t not in mods:
                    t = t.rsplit(".", 1)[0] if "." in t else ""
                if t and t != mod:
                    edges[mod].add(t)
    return edges


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one vertex (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in list(edges):
        if v not in index:
            visit(v)
    return out


@pytest.fixture(scope="module")
def graph():
    mods = modules()
    return mods, imports(mods)


def test_every_module_has_a_layer(graph):
    mods, _ = graph
    assert sorted({unit(m) for m in mods} - set(LAYER_OF)) == []


def test_no_cycle_between_files(graph):
    _, edges = graph
    assert cycles(edges) == []


def test_no_cycle_between_packages(graph):
    _, edges = graph
    units = defaultdict(set)
    for a, bs in edges.items():
        for b in bs:
            if unit(a) != unit(b):
                units[unit(a)].add(unit(b))
    assert cycles(units) == []


def test_imports_go_down_the_layers(graph):
    _, edges = graph
    upward = sorted(f"{a} -> {b}" for a, bs in edges.items() for b in bs
                    if unit(a) != unit(b) and LAYER_OF[unit(b)] >= LAYER_OF[unit(a)])
    assert upward == []


def test_nothing_imports_a_moved_module():
    """The rooms that moved under `firefight.` (hierarchy, evaluation, baselines, training) are not
    importable by their old top-level names anywhere in the repository."""
    old = re.compile(r"^\s*(from|import) (hierarchy|evaluation|baselines|training)(\.|\s)", re.M)
    found = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*.py")
             if ".venv" not in p.parts and old.search(p.read_text())]
    assert found == []


def test_the_numba_cache_key_lists_every_kernel_file():
    """sim_node's cache folder is keyed by the files with compiled kernels (numba keys its cache by
    a function's own file only); a kernel file missing from the list would run stale code."""
    from sim_node import KERNEL_FILES
    mods = modules()
    with_kernels = sorted(str(p.relative_to(ROOT)) for p in mods.values()
                          if re.search(r"^\s*@(numba\.)?(njit|jit|vectorize|guvectorize)\b", p.read_text(), re.M))
    assert sorted(KERNEL_FILES) == with_kernels
