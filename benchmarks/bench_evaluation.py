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
(``wall_split.py``).  With ``--rounds N`` it runs the grid N times on each worker count, the
order alternating (1 then 2 workers, then 2 then 1, ...), so that a drift of the machine's
speed falls on both; the speed-up and the split are then those of the summed times.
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

from eval_grid import add_grid_arguments, grid_specs, run_times_s  # noqa: E402
from wall_split import add_rounds_argument, alternating, split_line  # noqa: E402
from ftc_eval.harness import evaluate  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_grid_arguments(p)
    add_rounds_argument(p, 'passes per worker count')
    args = p.parse_args(argv)
    specs = grid_specs(args)
    print(f'{len(specs)} runs, {args.duration:.0f} simulated s each, '
          f'{os.cpu_count()} CPUs; load average before: {os.getloadavg()}')
    walls = {1: 0.0, 2: 0.0}
    times: dict[int, list] = {1: [], 2: []}
    for r, workers in alternating((1, 2), args.rounds):
        cache = Path(tempfile.mkdtemp(prefix=f'ftc-bench-eval-{workers}-'))
        try:
            t0 = time.perf_counter()
            result = evaluate(specs, workers=workers, cache_dir=cache, use_cache=False)
            wall = time.perf_counter() - t0
        finally:
            shutil.rmtree(cache, ignore_errors=True)
        walls[workers] += wall
        times[workers].append(run_times_s(result.records))
        print(f'round {r}, workers={workers}: {wall:.1f} s wall, {result.ran} runs '
              f'({sum(times[workers][-1]):.1f} s in the runs), '
              f'{len(result.failed)} failed', flush=True)
    print(f'speed-up of 2 workers over 1: {walls[1] / walls[2]:.2f}x (target >= 1.8x; '
          f'summed over {args.rounds} round(s))')
    print(split_line(walls[1], times[1], walls[2], times[2]))
    return 0


if __name__ == '__main__':
    sys.exit(main())
