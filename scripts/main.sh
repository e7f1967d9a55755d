#!/usr/bin/env bash
# Quick start, part 1: set up .venv and run the main job on the shipped defaults:
# the high-demand incident scenario on the corridor with no freeway control, printing the
# paper's metrics. Extra arguments go to run_scenario (e.g. --scenario moderate --seed 2).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_env.sh
exec .venv/bin/run_scenario "$@"
