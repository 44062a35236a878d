#!/usr/bin/env bash
# Every suite x every method on the same seeded instances: the numbers of docs/RESULTS.md.
#   bash bench/run_suites.sh [RUNS=50] [OUT=out/results]
# Budget on the 2-core development machine: 50 runs took 9 min idle (2026-12-14), about 35 min
# shared with other work on the calibrated suites (2026-12-15).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
RUNS=${1:-50}
OUT=${2:-out/results}
METHODS=greedy,astar_greedy,scripted,reference,random
for suite in static dynamic-low dynamic-medium dynamic-high scale-small scale-medium scale-large; do
  .venv/bin/firefight eval --suite "$suite" --methods "$METHODS" --runs "$RUNS" --out "$OUT/$suite" --quiet
done
.venv/bin/firefight plot "$OUT"
