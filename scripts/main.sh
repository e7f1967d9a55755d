#!/usr/bin/env bash
# Quick start, part 1: set up .venv and run the main job on the shipped defaults: the
# high-demand incident scenario on the corridor, the shipped coordinated Q-learning agent
# beside no freeway control (seed 1, the two runs in parallel), printing the paper's metrics
# with the change against no control. Tables and plots go to evaluation/main_job/.
# Extra arguments replace the defaults and go to `evaluate` (e.g. --scenario moderate
# --controller none --controller feedback --seeds 1-3).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_env.sh
if [ "$#" -eq 0 ]; then
  set -- --scenario high_incident --controller none --controller ql_coordinated --seeds 1 \
         --workers 2 --no-cache --out evaluation/main_job
fi
exec .venv/bin/evaluate "$@"
