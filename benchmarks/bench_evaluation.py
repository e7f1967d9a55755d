"""Benchmark (not a test): wall time of an evaluation on 1 and on 2 worker processes.

Runs the same grid twice through ``ftc_eval.harness.evaluate``, side by side in one call,
each time into a fresh, empty cache (so every run really runs), first with 1 worker, then
with 2, and prints both wall times and the speed-up (target >= 1.8x on 2 free cores).

    .venv/bin/python benchmarks/bench_evaluation.py                  # default small grid
    .venv/bin/python benchmarks/bench_evaluation.py --seeds 1-2 --duration 1200 \
        --scenario moderate --scenario high --controller none --controller alinea

The default grid is 2 scenarios x 2 controllers x 2 seeds = 8 runs of 20 simulated minutes.
The two cores must be free for the figure to mean anything.

It also splits the 2-worker wall time into contention, tail and overhead
(``wall_split.py``).
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import shutil
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from eval_grid import add_grid_arguments, grid_specs, runs_time_s  # noqa: E402
from wall_split import split_line  # noqa: E402
from ftc_eval.harness import evaluate  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_grid_arguments(p)
    args = p.parse_args(argv)
    specs = grid_specs(args)
    print(f'{len(specs)} runs, {args.duration:.0f} simulated s each, '
          f'{os.cpu_count()} CPUs; load average before: {os.getloadavg()}')
    walls, runs_s, times = {}, {}, {}
    for workers in (1, 2):
        cache = Path(tempfile.mkdtemp(prefix=f'ftc-bench-eval-{workers}-'))
        try:
            t0 = time.perf_counter()
            result = evaluate(specs, workers=workers, cache_dir=cache, use_cache=False)
            walls[workers] = time.perf_counter() - t0
        finally:
            shutil.rmtree(cache, ignore_errors=True)
        runs_s[workers] = runs_time_s(result.records)
        times[workers] = [r.get('wall_s') or 0.0 for r in result.records]
        print(f'workers={workers}: {walls[workers]:.1f} s wall, {result.ran} runs '
              f'({runs_s[workers]:.1f} s in the runs), {len(result.failed)} failed')
    print(f'speed-up of 2 workers over 1: {walls[1] / walls[2]:.2f}x (target >= 1.8x)')
    print(split_line(walls[1], [times[1]], walls[2], [times[2]]))
    return 0


if __name__ == '__main__':
    sys.exit(main())
