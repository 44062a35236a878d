# firefight: build and run targets.
#   make demo   - install into .venv (once) and run the static demo, writing out/
#   make test   - install into .venv (once) and run the test suite
#   make bench  - run the simulator benchmark
#   make clean  - remove .venv, out/ and the numba cache

PYTHON ?= python3
VENV := .venv

# Keep numba's compiled-kernel cache inside the repo (git-ignored).
NUMBA_CACHE_DIR ?= $(CURDIR)/.numba_cache
export NUMBA_CACHE_DIR

.PHONY: demo test bench clean

# Re-install whenever the dependencies change; every version is pinned in constraints.txt.
$(VENV)/.installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -c constraints.txt -e '.[test,bench]'
	touch $@

demo: $(VENV)/.installed
	mkdir -p out
	$(VENV)/bin/firefight sim --suite static --seed 0 --method scripted \
		--render out/demo_map.png --json out/demo_metrics.json

test: $(VENV)/.installed
	$(VENV)/bin/python -m pytest

bench: $(VENV)/.installed
	$(VENV)/bin/python bench/bench_sim.py

clean:
	rm -rf $(VENV) out .numba_cache
