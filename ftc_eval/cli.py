"""``evaluate``: run scenarios x controllers x seeds and write the paper's tables and figures.

    evaluate                                  # the paper's 4 scenarios x 5 controllers x 10 seeds
    evaluate --scenario high_incident --controller none --controller feedback --seeds 1-3
    evaluate --seeds 1-2 --workers 2 --out evaluation
    evaluate --seeds 1-10 --workers 64 --backend ray --address HEAD:6379   # on a Ray cluster

Writes to --out: ``results.md`` (also printed), ``results.csv``, ``results.json``,
``runs.json`` (every run's record), ``density_<scenario>.png``, ``improvements.png``,
``time_space_<scenario>_<controller>.png`` (each on its lowest seed).
Finished runs are cached by config hash (``--cache-dir``, default
``~/.cache/ftc_ros/evaluation``): rerunning after an interruption only runs what is left.
``--records docs/results`` also reads the records committed in the repository (read-only),
so ``evaluate --seeds 1-10 --records docs/results`` reprints docs/RESULTS.md's tables.
Exit status: 0 all runs ok, 1 some runs failed (reported with their seeds; the tables use
the rest), 2 bad input (nothing was run).
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
import shlex
import subprocess
import sys
import time

from ftc_contracts.config import ConfigError
from ftc_contracts.console import error, note, warning
from ftc_contracts.files import (FileKind, check_folder, check_output_file, hold_file, json_of,
                                 json_text, make_folder, write_text_atomic)
from ftc_contracts.processes import stops_on_ctrl_c
from ftc_ros import backends
from ftc_ros.agent.config import load_agent_config
from ftc_ros.registry import add_config_arguments, shipped_constants
from sim_ros.network.spec import load_network_spec
from sim_ros.scenario import load_scenarios
from sim_ros.sumo_seam import PINNED_SUMO, SEED_LIMIT, sumo_version

from . import plots, report
from .harness import (DEFAULT_CONTROLLERS, DEFAULT_SCENARIOS, EvaluationError, check_times,
                      default_cache_dir, evaluate, grid)


#: What each file evaluate writes into --out must be, already there, to be replaced: the
#: same file of an earlier evaluation (another file of that name is kept, and the
#: evaluation refused before any run).
OUTPUTS = {
    'results.md': FileKind("an evaluation's results.md",
                           lambda p: p.read_bytes()[:10] == b'Command: `'),
    'results.csv': FileKind("an evaluation's results.csv",
                            lambda p: p.read_bytes().startswith(b'scenario,controller,metric,')),
    'results.json': FileKind("an evaluation's results.json",
                             lambda p: isinstance(j := json_of(p), dict)
                             and {'meta', 'results'} <= set(j)),
    'runs.json': FileKind("an evaluation's runs.json",
                          lambda p: isinstance(json_of(p), list)),
}


def parse_seeds(text: str) -> list[int]:
    """'1-10' -> 1..10; '1,3,5-6' -> [1, 3, 5, 6]; raises ValueError on bad text."""
    seeds: list[int] = []
    parts = [part.strip() for part in text.split(',')]
    if len(parts) > 1 and not all(parts):   # '1,,2' or '1,': a seed left out by mistake?
        raise ValueError(f'{text!r}: an empty item between commas')
    for part in parts:
        if not part:
            continue
        if part.startswith('-'):
            raise ValueError(f'seeds must be >= 0, got {part!r}')
        if '-' in part:
            a, b = part.split('-', 1)
            try:
                lo, hi = int(a), int(b)
            except ValueError:
                raise ValueError(f'{part!r} is not a seed range like 1-10') from None
            if hi < lo:
                raise ValueError(f'empty seed range {part!r}')
            if hi >= SEED_LIMIT:
                raise ValueError(f"{part!r}: SUMO's seeds are below 2**31")
            seeds.extend(range(lo, hi + 1))
        else:
            try:
                seeds.append(int(part))
            except ValueError:
                raise ValueError(f'{part!r} is not a seed (an integer) or a range like '
                                 '1-10') from None
    if not seeds:
        raise ValueError(f'no seeds in {text!r}')
    if any(s < 0 for s in seeds):
        raise ValueError('seeds must be >= 0')
    if any(s >= SEED_LIMIT for s in seeds):
        raise ValueError("SUMO's seeds are below 2**31")
    return list(dict.fromkeys(seeds))


#: The figures an evaluation writes into its folder (glob patterns).
FIGURES = ('density_*.png', 'improvements.png', 'time_space_*.png')


def git_revision() -> str:
    """Short revision of the checkout, '+dirty' with uncommitted tracked changes."""
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=here,
                             capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'],
                               cwd=here, capture_output=True, text=True).stdout.strip()
        return rev + ('+dirty' if dirty else '')
    except (OSError, subprocess.CalledProcessError):
        return 'unknown'


def plotted_section(book, scenario: str) -> int:
    """The section a scenario's density plot shows by default: its network's incident
    section, else section 1."""
    spec = load_network_spec(book.get(scenario).network, book.networks_file)
    return spec.incident.section if spec.incident is not None else 1


def other_sumo(installed: str, no_cache: bool) -> str:
    """A warning where the installed SUMO is not the one the project pins ('' where it is,
    or where ``--no-cache`` runs everything on it): a run key does not hold SUMO's version,
    so a record of the cache or of ``--records`` is taken as the pinned SUMO made it."""
    if installed == PINNED_SUMO or no_cache:
        return ''
    return (f'SUMO {installed} is installed, not the {PINNED_SUMO} that the project '
            'pins and that made the committed records; a run key does not hold SUMO\'s '
            'version, so a run found in the cache or in --records is taken as it is '
            '(--no-cache runs them all on this SUMO)')


@stops_on_ctrl_c('evaluate', '; the runs that had finished are cached, and the same command '
                             'goes on from them')
def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='evaluate', description=__doc__.splitlines()[0])
    p.add_argument('--scenario', action='append',
                   help=f'scenario (repeat; default: {", ".join(DEFAULT_SCENARIOS)})')
    p.add_argument('--controller', action='append',
                   help=f'controller (repeat; default: {", ".join(DEFAULT_CONTROLLERS)})')
    p.add_argument('--seeds', default='1-10', help="seeds, e.g. '1-10' or '1,3,5' "
                   '(default 1-10; every controller gets the same seeds)')
    p.add_argument('--workers', type=int, default=1,
                   help='worker processes, one SUMO each (on Ray: the runs in flight)')
    p.add_argument('--out', type=Path, default=Path('evaluation'),
                   help='output folder (default ./evaluation)')
    p.add_argument('--cache-dir', type=Path, default=None,
                   help=f'run cache (default {default_cache_dir()})')
    p.add_argument('--records', type=Path, action='append', default=[],
                   help='a read-only folder of records, e.g. docs/results, read after the '
                        'cache with its subfolders (repeat); its runs are not run again (a '
                        'damaged record\'s is, named on stderr)')
    p.add_argument('--no-cache', action='store_true', help='rerun even cached runs')
    p.add_argument('--duration-override', type=float, default=None,
                   help='simulated duration per run, s (short test runs)')
    p.add_argument('--warmup-override', type=float, default=None,
                   help='warm-up per run, s (short test runs)')
    p.add_argument('--section', type=int, default=None,
                   help="section of the density plots (default: the network's incident "
                        'section, 4 on the corridor; else 1)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    p.add_argument('--scenarios-file', type=Path, default=None,
                   help='a scenarios.yaml to use instead of the shipped one (e.g. another '
                        'driver model, or a corridor of your own with its networks_file); '
                        'its runs are cached under their own keys')
    add_config_arguments(p, '; cached under its own bytes')
    backends.add_arguments(p)
    args = p.parse_args(argv)
    command = 'evaluate ' + shlex.join(argv if argv is not None else sys.argv[1:])
    try:
        backend = backends.from_arguments(args)
    except backends.BackendError as exc:
        error('evaluate', str(exc))
        return 2
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError as exc:
        error('evaluate', f'--seeds: {exc}')
        return 2
    scenarios = args.scenario or list(DEFAULT_SCENARIOS)
    controllers = list(dict.fromkeys(args.controller or DEFAULT_CONTROLLERS))
    try:   # what the runs need and where they go, before any run
        book = load_scenarios(args.scenarios_file)
        book.check_names(scenarios, defaulted=not args.scenario)
        check_times(args.duration_override, args.warmup_override,
                    {s: book.get(s) for s in scenarios})
        if args.section is not None:
            counts = {s: len(load_network_spec(book.get(s).network, book.networks_file)
                             .sections) for s in scenarios}
            if not 1 <= args.section <= max(counts.values()):
                raise ConfigError(f'--section {args.section}: the scenarios\' networks have '
                                  + ', '.join(f'{s} {n}' for s, n in counts.items())
                                  + ' sections')
    except (ConfigError, EvaluationError) as exc:
        error('evaluate', str(exc))
        return 2
    if 'none' not in controllers:
        note('evaluate', "without 'none' there is no % change column")
    for text in (shipped_constants(book.networks_file, controllers, args.agent_config,
                                   args.feedback_config),
                 other_sumo(sumo_version(), args.no_cache)):
        if text:
            warning('evaluate', text)
    specs = grid(scenarios, controllers, seeds, duration_s=args.duration_override,
                 warmup_s=args.warmup_override)
    started = time.strftime('%Y-%m-%d %H:%M:%S')
    revision = git_revision()  # of the code the runs start with, not of the tree at the end
    try:
        # Read now (rho* of the density plots), so a long evaluation does not meet a config
        # edited while it ran with the code it started with.
        agent_config = load_agent_config(args.agent_config)
        for flag, folder in (('--out', args.out), ('--cache-dir', args.cache_dir)):
            if folder is not None:
                check_folder(folder, f'{flag} {folder}')
        for name, kind in OUTPUTS.items():
            if (args.out / name).is_file():
                check_output_file(args.out / name, f'--out {args.out}: {name}', kind)
        # two evaluations into one folder would mix their tables and remove each other's
        # figures: the folder is held for the whole evaluation (a hidden lock beside it)
        out_lock = hold_file(args.out, '--out', 'another evaluate',  # noqa: F841 - held
                             folder=True)
    except ConfigError as exc:
        error('evaluate', str(exc))
        return 2
    try:
        result = evaluate(specs, workers=args.workers, cache_dir=args.cache_dir,
                          use_cache=not args.no_cache, progress=not args.no_progress,
                          scenarios_file=args.scenarios_file, backend=backend,
                          agent_config=args.agent_config,
                          feedback_config=args.feedback_config, records=args.records)
    except (EvaluationError, backends.BackendError) as exc:
        error('evaluate', str(exc))
        return 2
    if not any(r.get('status') == 'ok' for r in result.records):
        print_failures(result.failed)
        error('evaluate', f'no run succeeded; {args.out} is left as it was')
        return 1
    summary = report.summarise(result.records)
    descriptions = {s: book.get(s).description for s in scenarios}
    meta = dict(command=command.strip(), revision=revision, started=started,
                runs=len(specs), ran=result.ran, cached=result.cached,
                failed=len(result.failed), workers=args.workers, backend=backend.describe(),
                wall_s=round(result.wall_s, 1), seeds=seeds, scenarios=scenarios,
                controllers=controllers, duration_override_s=args.duration_override,
                warmup_override_s=args.warmup_override,
                scenarios_file=None if args.scenarios_file is None else str(args.scenarios_file),
                agent_config=None if args.agent_config is None else str(args.agent_config),
                feedback_config=None if args.feedback_config is None
                else str(args.feedback_config))
    head = (f'Command: `{meta["command"]}` at revision {meta["revision"]} ({started}); '
            f'{len(specs)} runs ({result.ran} run now, {result.cached} from the cache, '
            f'{len(result.failed)} failed), {args.workers} worker(s)'
            f'{" on " + backend.describe() if backend.is_ray else ""}, '
            f'{result.wall_s:.0f} s wall.\n\n')
    # a corridor of one's own is not the paper's, whatever its scenarios are called
    paper = book.networks_file is None
    text = head + report.markdown(summary, descriptions=descriptions, paper=paper)
    bar = report.bar_lines(result.records) if paper else []
    if bar:
        text += '\n' + '\n'.join(bar) + '\n'
        text += '\n' + '\n'.join(report.entry_lines(result.records)) + '\n'
    failures = report.failures_markdown(result.failed)
    if failures:
        text += '\n' + failures
    print(text, flush=True)
    try:   # the runs are in the cache whatever happens here
        make_folder(args.out, f'--out {args.out}')
        for name, content in (('results.md', text),
                              ('results.csv', report.csv_text(summary, paper=paper)),
                              ('results.json', report.json_text(summary, meta, paper=paper)),
                              ('runs.json', json_text(result.records, indent=None))):
            write_text_atomic(args.out / name, content)   # whole, whoever reads it meanwhile
        figures = []
        for scenario in scenarios:
            path = plots.density_plot(result.records, scenario,
                                      args.out / f'density_{scenario}.png',
                                      section=args.section or plotted_section(book, scenario),
                                      agent_config=agent_config)
            if path is not None:
                figures.append(path)
        if summary:
            figures.append(plots.improvement_bars(summary, args.out / 'improvements.png'))
        figures += plots.time_space_plots(result.records, args.out)
        stale = [f for pattern in FIGURES for f in sorted(args.out.glob(pattern))
                 if f not in figures]
        for f in stale:            # an earlier evaluation's into this folder: they would mix
            f.unlink()
        if stale:
            note('evaluate', f'removed {len(stale)} figure(s) of an earlier evaluation in '
                             f'{args.out}')
        missing = [s for s in scenarios if args.out / f'density_{s}.png' not in figures]
        for s in missing:
            warning('evaluate',
                    f'no density plot of section {args.section or plotted_section(book, s)} '
                    f'for {s}: no run there has that section')
    except (ConfigError, OSError) as exc:
        error('evaluate', f'--out {args.out}: the results could not be written ({exc}); '
                          'the runs are cached')
        return 1
    print('Figures: ' + ', '.join(str(f) for f in figures), file=sys.stderr)
    print_failures(result.failed)
    return 1 if result.failed else 0


def print_failures(failed: Sequence[dict]) -> None:
    for r in failed:
        error('evaluate', f'run failed: {r["scenario"]} / {r["controller"]} / seed '
                          f'{r["seed"]}: {r.get("error")}')


if __name__ == '__main__':
    sys.exit(main())
