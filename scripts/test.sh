#!/usr/bin/env bash
# Quick start, part 2: set up .venv and run the tests. Extra arguments go to pytest
# (e.g. -m "not slow" for the fast tier).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_env.sh
# Isolate DDS for the ROS tests: localhost only; test/conftest.py claims domain ids of
# this run's own (unless ROS_DOMAIN_ID is set).
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
exec .venv/bin/python -m pytest -q "$@"
