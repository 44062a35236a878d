#!/usr/bin/env bash
# The ROS graph tests (`pytest -m ros`) RUNS times in a row (default 5) beside two busy-loop
# processes (one per core of a 2-core machine), each run's pass/fail counts and wall time printed;
# the busy loops are killed by their pids at the end. Exit status 1 if any run failed.
#     bench/graph_under_load.sh [RUNS] [extra pytest args]
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
runs=${1:-5}; shift || true
export NUMBA_CACHE_DIR=${NUMBA_CACHE_DIR:-$PWD/.numba_cache}
python3 -c "while True: pass" & busy1=$!
python3 -c "while True: pass" & busy2=$!
trap 'kill $busy1 $busy2 2>/dev/null' EXIT
echo "busy loops: pids $busy1 $busy2"
failed=0
for i in $(seq 1 "$runs"); do
    start=$(date +%s)
    out=$(.venv/bin/python -m pytest -m ros -p no:cacheprovider "$@" 2>&1)
    rc=$?
    summary=$(printf '%s\n' "$out" | grep -E '(passed|failed|error)' | tail -1)
    echo "run $i: rc $rc, $summary, wall $(( $(date +%s) - start )) s, load average $(cut -d' ' -f1-3 /proc/loadavg)"
    if [ $rc -ne 0 ]; then failed=1; printf '%s\n' "$out" | tail -60; fi
done
exit $failed
