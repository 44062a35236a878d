#!/usr/bin/env bash
# docs/calibration.md: choose the readings on the calibration seeds, then report on seeds 0-49.
#   bash bench/run_calibration.sh [OUT=out]
# Budget on the 2-core development machine, sharing it: about 15 min for the choices, 10 for the report.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
OUT=${1:-out}
.venv/bin/python bench/calibration_choices.py --seeds 20000-20049 --out "$OUT/calib-choices"
.venv/bin/firefight calibrate --runs 50 --out "$OUT/calibration" --quiet \
  --include "$OUT/calib-choices/choices.md" --include bench/calibration_notes.md --doc docs/calibration.md
