"""Command line of the cycle model calibration: ``calibrate_signals``.

Resolves the options into :class:`~arterial_ros.calibration.design.CalibrationSettings`
(``--quick`` changes the defaults), runs :func:`arterial_ros.calibration.report.calibrate`,
prints the summary and writes the fitted model YAML and the figure. Exit status 0, or 2
with a one-line error for bad input, config or simulation errors.

Units: demand veh/h, time s. See docs/SIGNALS.md for the choices and the results.

    calibrate_signals [--points N] [--reps R] [--seed S] [--workers W] [--duration-s T]
                      [--warmup-s T] [--drain-max-s T] [--max-y Y] [--y-strata Y ...]
                      [--cycles S ...] [--left-phase {paper,per_lane}] [--quick]
                      [--out config/cycle_model.yaml] [--plot docs/figures/cycle_model.png]
                      [--no-progress]
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import shlex
import sys

from arterial_ros.calibration.design import (DEFAULT_DRAIN_MAX_S, DEFAULT_DURATION_S,
                                             DEFAULT_MAX_Y, DEFAULT_POINTS, DEFAULT_REPS,
                                             DEFAULT_SEED, DEFAULT_WARMUP_S, DEFAULT_WORKERS,
                                             DEFAULT_Y_STRATA, CalibrationSettings)
from arterial_ros.calibration.report import (REPO_ROOT, calibrate, format_summary, plot_result,
                                             write_cycle_model)
from arterial_ros.calibration_math import BASE_CYCLE_S, CYCLE_OPTIONS_S, CalibrationInputError
from ftc_contracts.config import ConfigError
from ftc_contracts.console import error
from ftc_contracts.files import FIGURE_FILE, check_output_file, hold_file, written_by
from ftc_contracts.processes import WorkerLost, stops_on_ctrl_c
from sim_ros.network import NetworkBuildError
from sim_ros.sumo_seam import SimulationError

DEFAULT_OUT = 'config/cycle_model.yaml'
DEFAULT_PLOT = 'docs/figures/cycle_model.png'

QUICK = {'points': 3, 'reps': 1, 'cycles_s': (40, 60, 120), 'duration_s': 300.0,
         'warmup_s': 60.0, 'drain_max_s': 300.0}
"""``--quick``: a smoke-sized calibration (3 points x 3 cycles x 1 rep of 5 minutes)."""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='calibrate_signals',
        description='Calibrate the cycle length model Tc = alpha1 ln(Tl/(1-Y)) + alpha2 in '
                    'SUMO on the isolated intersection (Yuan & Ioannou, "Cycle Length '
                    'Model"). See docs/SIGNALS.md.')
    p.add_argument('--points', type=int, help=f'demand points (default {DEFAULT_POINTS}; '
                   f'quick {QUICK["points"]})')
    p.add_argument('--reps', type=int, help=f'repetitions per point and cycle (default '
                   f'{DEFAULT_REPS}; quick {QUICK["reps"]})')
    p.add_argument('--seed', type=int, default=DEFAULT_SEED,
                   help=f'design seed (default {DEFAULT_SEED})')
    p.add_argument('--workers', type=int, default=DEFAULT_WORKERS,
                   help=f'SUMO processes at a time (default {DEFAULT_WORKERS})')
    p.add_argument('--duration-s', type=float, help=f'end of the arrivals, s (default '
                   f'{DEFAULT_DURATION_S:g}; quick {QUICK["duration_s"]:g})')
    p.add_argument('--warmup-s', type=float, help=f'start of the measured departures, s '
                   f'(default {DEFAULT_WARMUP_S:g}; quick {QUICK["warmup_s"]:g})')
    p.add_argument('--drain-max-s', type=float, help=f'longest run-out after the arrivals '
                   f'end, s (default {DEFAULT_DRAIN_MAX_S:g}; quick {QUICK["drain_max_s"]:g})')
    p.add_argument('--max-y', type=float, default=DEFAULT_MAX_Y,
                   help=f'reject design candidates with Y >= this (default {DEFAULT_MAX_Y})')
    p.add_argument('--y-strata', type=float, nargs='*', metavar='Y',
                   default=list(DEFAULT_Y_STRATA),
                   help='inner edges of the Y strata that share the points equally (default '
                        f'{" ".join(map(str, DEFAULT_Y_STRATA))}; none: plain rejection)')
    p.add_argument('--cycles', type=int, nargs='+', metavar='S',
                   help='cycles to simulate, s (default 40 50 ... 180; quick 40 60 120); '
                        f'must include {BASE_CYCLE_S}')
    p.add_argument('--left-phase', choices=('paper', 'per_lane'), default='paper',
                   help="phase 5's flow ratio: the paper's sum over the approach (default) "
                        'or its critical lane (docs/SIGNALS.md)')
    p.add_argument('--quick', action='store_true',
                   help='smoke-sized run (3 points x 3 cycles x 1 rep of 5 min); writes '
                        'files only where --out / --plot are given')
    p.add_argument('--out', type=Path, help=f'fitted model YAML (default {DEFAULT_OUT} of a '
                   'source checkout; none with --quick; an installed package needs it)')
    p.add_argument('--plot', type=Path, help=f'figure (default {DEFAULT_PLOT} of a source '
                   'checkout; none with --quick; an installed package needs it)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def settings_from_args(args: argparse.Namespace) -> CalibrationSettings:
    """Resolve the CLI options (``--quick`` changes the defaults) into settings."""
    quick = args.quick

    def pick(value, full, quick_value):
        return value if value is not None else (quick_value if quick else full)

    return CalibrationSettings(
        n_points=pick(args.points, DEFAULT_POINTS, QUICK['points']),
        reps=pick(args.reps, DEFAULT_REPS, QUICK['reps']),
        seed=args.seed,
        cycles_s=tuple(pick(args.cycles, CYCLE_OPTIONS_S, QUICK['cycles_s'])),
        duration_s=pick(args.duration_s, DEFAULT_DURATION_S, QUICK['duration_s']),
        warmup_s=pick(args.warmup_s, DEFAULT_WARMUP_S, QUICK['warmup_s']),
        drain_max_s=pick(args.drain_max_s, DEFAULT_DRAIN_MAX_S, QUICK['drain_max_s']),
        max_y=args.max_y, y_strata=tuple(args.y_strata), left_phase=args.left_phase)


@stops_on_ctrl_c('calibrate_signals')
def main(argv: list[str] | None = None) -> int:
    """``calibrate_signals``: run the calibration, print the summary, write the outputs."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(argv)
    # the defaults are the checkout's own files; an installed package (colcon, pip) is not
    # written into: its outputs go where the user says
    checkout = (REPO_ROOT / 'package.xml').is_file() and (REPO_ROOT / DEFAULT_OUT).is_file()
    if not checkout and not args.quick and (args.out is None or args.plot is None):
        error('calibrate_signals',
              f'give --out and --plot (the defaults, config/{Path(DEFAULT_OUT).name} and its '
              f"figure, are a source checkout's; this one is installed in {REPO_ROOT})")
        return 2
    out = args.out if args.out is not None or args.quick else REPO_ROOT / DEFAULT_OUT
    plot = args.plot if args.plot is not None or args.quick else REPO_ROOT / DEFAULT_PLOT
    try:
        if args.workers < 1:
            raise CalibrationInputError(f'--workers must be >= 1, got {args.workers}')
        settings = settings_from_args(args)
        held = []    # another calibration writing them would mix its fit and plot with ours
        for flag, path, kind in (('--out', out, written_by('calibrate_signals')),
                                 ('--plot', plot, FIGURE_FILE)):
            if path is not None:           # before the calibration's runs, not after them
                check_output_file(path, f'{flag} {path}', kind)
                held.append(hold_file(path, flag, 'another calibrate_signals'))
        result = calibrate(settings, workers=args.workers,
                           progress=not args.no_progress,
                           command=shlex.join(['calibrate_signals', *argv]))
    except (CalibrationInputError, ConfigError, NetworkBuildError, SimulationError) as exc:
        error('calibrate_signals', str(exc))
        return 2
    except WorkerLost as exc:      # nothing written: the fit needs every run
        error('calibrate_signals', f'{exc}; nothing was written')
        return 1
    print(format_summary(result))
    refused = result.fit.alpha1 < 0.0        # load_cycle_model would refuse such a model
    if out is not None and not refused:
        write_cycle_model(out, result)
        print(f'wrote {_shown(out)}')
    # a refused fit's figure only where --plot names it: the default is the shipped model's
    if plot is not None and (not refused or args.plot is not None):
        plot_result(result, plot)
        print(f'wrote {_shown(plot)}')
    if refused:
        error('calibrate_signals',
              f'the fit\'s alpha1 = {result.fit.alpha1:.2f} s is negative (a cycle that '
              'shortens as the flow ratio grows): no model written'
              + ('' if args.plot is not None else ' (--plot FILE draws the fit)')
              + '; more points (--points, --reps) or a wider range of Y (--max-y) give the '
              'slope')
        return 1
    return 0


def _shown(path: Path) -> str:
    """``path`` relative to the working directory when it lies below it."""
    try:
        return str(Path(path).resolve().relative_to(Path(os.getcwd()).resolve()))
    except ValueError:
        return str(path)


if __name__ == '__main__':
    sys.exit(main())
