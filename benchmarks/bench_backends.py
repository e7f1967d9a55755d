"""Benchmark (not a test): the Ray backend's overhead against local worker processes.

Runs the same evaluation grid through ``ftc_eval.harness.evaluate`` on both backends, side
by side in one call, each time into a fresh, empty cache (so every run really runs): first
on ``--workers`` local processes, then as Ray tasks on a local Ray instance of as many CPUs
(started and shut down by the call, so its wall time includes Ray's start).  Prints both
wall times, their ratio (target: Ray at most 1.05x the local wall time) and whether the
records are the same.  With ``--episodes N`` it also trains N episodes on both backends and
prints the training episodes per core-hour.

    .venv/bin/python benchmarks/bench_backends.py                     # 8 corridor runs
    .venv/bin/python benchmarks/bench_backends.py --scenario smoke --controller none \
        --seeds 1-4 --duration 600 --warmup 120                      # 4 short runs
    .venv/bin/python benchmarks/bench_backends.py --episodes 4        # and training

The default grid is 2 scenarios x 2 controllers x 2 seeds = 8 runs of 20 simulated minutes.
The cores must be free for the figures to mean anything.
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import shutil
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from eval_grid import add_grid_arguments, grid_specs, run_times_s  # noqa: E402
from ftc_eval.harness import evaluate  # noqa: E402
from ftc_ros.agent.config import load_agent_config  # noqa: E402
from ftc_ros.backends import BACKENDS, Backend  # noqa: E402
from ftc_ros.training.coordinated import train  # noqa: E402
from ftc_ros.training.loop import TrainingOptions  # noqa: E402


def _without_wall_time(records) -> str:
    """The records less their wall times, as canonical JSON: equal texts are equal records
    (a metric of a run with no finished trip is NaN, and NaN == NaN is False)."""
    return json.dumps([{k: v for k, v in r.items() if k != 'wall_s'} for r in records],
                      sort_keys=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_grid_arguments(p)
    p.add_argument('--workers', type=int, default=2, help='processes, or Ray tasks in flight')
    p.add_argument('--episodes', type=int, default=0,
                   help='training episodes per backend (0: no training figure)')
    p.add_argument('--train-seed', type=int, default=1)
    args = p.parse_args(argv)
    specs = grid_specs(args)
    print(f'{len(specs)} runs, {args.duration:.0f} simulated s each, {args.workers} workers, '
          f'{os.cpu_count()} CPUs; load average before: {os.getloadavg()}')
    walls, records = {}, {}
    for name in BACKENDS:
        cache = Path(tempfile.mkdtemp(prefix=f'ftc-bench-backend-{name}-'))
        try:
            t0 = time.perf_counter()
            result = evaluate(specs, workers=args.workers, cache_dir=cache, use_cache=False,
                              backend=Backend(name))
            walls[name] = time.perf_counter() - t0
        finally:
            shutil.rmtree(cache, ignore_errors=True)
        records[name] = _without_wall_time(result.records)
        runs_s = sum(run_times_s(result.records))
        print(f'evaluate, {name}: {walls[name]:.1f} s wall, {result.ran} runs '
              f'({runs_s:.1f} s in the runs), {len(result.failed)} failed')
    print(f'evaluate, Ray over local: {walls["ray"] / walls["local"]:.3f}x (target <= 1.05x); '
          f'records the same: {records["ray"] == records["local"]}')
    if args.episodes > 0:
        config = load_agent_config()
        tables = {}
        for name in BACKENDS:
            t0 = time.perf_counter()
            result = train(config, TrainingOptions(args.episodes, args.train_seed, args.workers,
                                                   backend=Backend(name)))
            wall = time.perf_counter() - t0
            tables[name] = [a.tobytes() for a in result.table.to_arrays()]
            per_core_h = args.episodes / (wall * args.workers / 3600.0)
            print(f'train, {name}: {args.episodes} episodes ({config.scenario}) in '
                  f'{wall:.1f} s wall on {args.workers} workers: '
                  f'{per_core_h:.0f} episodes per core-hour')
        print(f'train: tables the same: {tables["ray"] == tables["local"]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
