# firefight: build and run targets.
#   make demo   - install into .venv (once) and run the static demo on the ROS 2 node graph, writing out/
#   make test   - install into .venv (once) and run the whole test suite (CI: .ci/run)
#   make test-fast - the development loop: every test not marked `ros` or `slow` (under 2 min)
#   make test-ros  - only the ROS 2 node-graph tests (tests/test_graph*.py)
#   make test-slow - only the tests `make test-fast` leaves out
#   (tiers and change detectors: tests/README.md)
#   make bench  - run the simulator benchmark
#   make clean  - remove .venv, out/ and the numba cache

PYTHON ?= python3
VENV := .venv

# Keep numba's compiled-kernel cache inside the repo (git-ignored).
NUMBA_CACHE_DIR ?= $(CURDIR)/.numba_cache
export NUMBA_CACHE_DIR

.PHONY: demo test test-fast test-ros test-slow bench clean

# Re-install whenever the dependencies change; every version is pinned in constraints.txt.
$(VENV)/.installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -c constraints.txt -e '.[test,bench,ros,torch]'
	touch $@

# The graph: 1 simulator + 1 command centre + 3 base + 10 UAV nodes, one process each, in lockstep.
# The trained policy under policies/hmappo/ once one is committed; the scripted hierarchy until then.
DEMO_POLICY := $(if $(wildcard policies/hmappo/policy.json),--policy policies/hmappo,)

demo: $(VENV)/.installed
	mkdir -p out
	$(VENV)/bin/python ros2_ws/launch.py --suite static --seed 0 $(DEMO_POLICY) --json out/demo_metrics.json

test: $(VENV)/.installed
	$(VENV)/bin/python -m pytest

test-fast: $(VENV)/.installed
	$(VENV)/bin/python -m pytest -m "not ros and not slow"

test-ros: $(VENV)/.installed
	$(VENV)/bin/python -m pytest -m ros

test-slow: $(VENV)/.installed
	$(VENV)/bin/python -m pytest -m "ros or slow"

bench: $(VENV)/.installed
	$(VENV)/bin/python bench/bench_sim.py

clean:
	rm -rf $(VENV) out .numba_cache
