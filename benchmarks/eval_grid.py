"""The small evaluation grid the harness benchmarks share (bench_evaluation, bench_backends):
its command-line options, the run specs they give, and the run times of its records.

Default: 2 scenarios (moderate, high) x 2 controllers (none, alinea) x 2 seeds = 8 runs of
20 simulated minutes (10 of them warm-up).
"""
from __future__ import annotations

import argparse
from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ftc_eval.cli import parse_seeds  # noqa: E402
from ftc_eval.harness import RunSpec, grid  # noqa: E402


def add_grid_arguments(p: argparse.ArgumentParser) -> None:
    """``--scenario``, ``--controller``, ``--seeds``, ``--duration`` (s), ``--warmup`` (s)."""
    p.add_argument('--scenario', action='append')
    p.add_argument('--controller', action='append')
    p.add_argument('--seeds', default='1-2')
    p.add_argument('--duration', type=float, default=1200.0, help='simulated s per run')
    p.add_argument('--warmup', type=float, default=600.0, help='warm-up s per run')


def grid_specs(args: argparse.Namespace) -> list[RunSpec]:
    """The run specs of parsed grid options."""
    return grid(args.scenario or ['moderate', 'high'], args.controller or ['none', 'alinea'],
                parse_seeds(args.seeds), duration_s=args.duration, warmup_s=args.warmup)


def run_times_s(records) -> list[float]:
    """Each record's time inside its run (``wall_s``, 0 for a run that has none), s."""
    return [r.get('wall_s') or 0.0 for r in records]
