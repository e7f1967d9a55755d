"""``train_agent``: Q-learning on the single-section network or the corridor (docs/AGENT.md).

    train_agent --episodes N --workers 2 --seed S --out PATH [--resume PATH]
    train_agent --scenario corridor_training --resume PATH --episodes N
    train_agent --uncoordinated --episodes N --out FOLDER
    train_agent --episodes N --workers 64 --backend ray --address HEAD:6379 --config A.yaml
        # on a Ray cluster; A.yaml: training.batch_episodes 64 (a batch runs at once)
    inspect_table [--table PATH]      # what a table holds, by density bin
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import contextlib
import os
from pathlib import Path
import sys
import time

from ftc_contracts.config import ConfigError
from ftc_contracts.console import error, warning
from ftc_contracts.files import check_output_file, hold_file, make_folder
from ftc_contracts.processes import stops_on_ctrl_c
from sim_ros.scenario import load_scenarios
from sim_ros.sumo_seam import seed_problem

from .. import backends
from ..agent.config import load_agent_config
from ..agent.controller import load_config_table
from ..agent.qtable_io import QTABLE_FILE, QTableError, load_qtable
from ..agent.table_report import format_summary, summarise
from ..baselines.uncoordinated import DATA_DIR, table_paths
from .coordinated import changed_reward, train
from .loop import TrainingOptions
from .uncoordinated import train_uncoordinated


def _warn_idle_workers(workers: int, config, config_file) -> None:
    """A batch's episodes run on one frozen copy of the table: more workers than
    ``training.batch_episodes`` wait (say so, once)."""
    if workers > config.batch_episodes:
        warning('train_agent',
                f'--workers {workers}: at most training.batch_episodes = '
                f'{config.batch_episodes} episodes run at once '
                f'({config_file or "config/agent.yaml"}); the other workers wait. A copy of '
                'agent.yaml with a larger batch_episodes (--config) uses them; a seed then '
                'gives another table')


@stops_on_ctrl_c('train_agent')
def main(argv: Sequence[str] | None = None) -> int:
    """``train_agent``: offline training; defaults from ``config/agent.yaml``."""
    parser = argparse.ArgumentParser(prog='train_agent', description=__doc__.splitlines()[0])
    parser.add_argument('--config', type=Path, default=None,
                        help='agent config (default: config/agent.yaml)')
    parser.add_argument('--episodes', type=int, default=None, help='episodes to run now')
    parser.add_argument('--workers', type=int, default=None, help='worker processes')
    parser.add_argument('--seed', type=int, default=None, help='training seed')
    parser.add_argument('--out', type=Path, default=None,
                        help="Q-table file to write (default: --resume's file, else the agent "
                             "config's table_path; the shipped ftc_ros/data/qtable.npz is "
                             "replaced only when --out names it)")
    parser.add_argument('--resume', type=Path, default=None,
                        help='continue from this saved table (its seed unless --seed)')
    parser.add_argument('--scenario', default=None,
                        help="training scenario of scenarios.yaml (default: the config's "
                             "training.scenario, the single section; corridor_training "
                             "learns on the corridor, every section updating the one table)")
    parser.add_argument('--scenarios-file', type=Path, default=None,
                        help='a scenarios.yaml of your own to take --scenario from (with its '
                             'networks_file: a corridor of your own; docs/CORRIDOR.md)')
    parser.add_argument('--save-every', type=int, default=1, metavar='N',
                        help='save the table after every N batches and after the last '
                             '(default 1; a killed run goes on from the last save with '
                             '--resume OUT)')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    parser.add_argument('--uncoordinated', action='store_true',
                        help='train the three uncoordinated sub-agents (VSL, RM, LC; no '
                        'arterial state); --out is then a folder receiving '
                        'qtable_uncoordinated_<vsl|rm|lc>.npz (ftc_ros/data, the shipped '
                        'ones, only when --out names it)')
    backends.add_arguments(parser)
    args = parser.parse_args(argv)
    if args.seed is not None and seed_problem(args.seed):
        parser.error(f'--seed {seed_problem(args.seed)}')
    try:
        backend = backends.from_arguments(args)
    except backends.BackendError as exc:
        error('train_agent', str(exc))
        return 2
    if args.uncoordinated:
        return _main_uncoordinated(args, backend)
    out, started = None, time.time()
    try:
        config = load_agent_config(args.config)
        table, done, prior, seed = None, 0, {}, args.seed
        if args.resume is not None:
            loaded = load_qtable(args.resume, expected_spec=config.spec())
            table = loaded.table
            done = int(loaded.metadata.get('episodes', 0))
            prior = loaded.metadata
            if seed is None:
                seed = loaded.metadata.get('seed')
            changed = changed_reward(prior.get('agent'), config)
            if changed:   # a table of two rewards: said, and kept in its metadata
                warning('train_agent',
                        f'--resume {args.resume} was trained under another agent config '
                        f'({"; ".join(changed)}): its values will mix the two (the '
                        "table's agent_history keeps the old one)")
        seed = config.seed if seed is None else int(seed)
        out = args.out or _not_shipped(args.resume or config.resolved_table_path())
        check_output_file(out, f'--out {out}', QTABLE_FILE)          # before any episode
        _warn_replaced(out, args.resume)
        book = load_scenarios(args.scenarios_file)
        scenario = _training_scenario(book, args.scenario, config)
        lock = hold_file(out, '--out', 'another train_agent')
        _warn_idle_workers(_given(args.workers, config.workers), config, args.config)
        options = TrainingOptions(_given(args.episodes, config.episodes), seed,
                                  _given(args.workers, config.workers), out=out,
                                  progress=not args.no_progress, scenario=scenario,
                                  book=book, backend=backend, save_every=args.save_every)
        with lock:
            result = train(config, options, table=table, episodes_done=done, prior=prior)
    except (ConfigError, QTableError, FileNotFoundError, ValueError,
            backends.BackendError) as exc:
        error('train_agent', str(exc))
        return 2
    except OSError as exc:   # a table unreadable, or not saved after all (the disk filled)
        error('train_agent', str(exc) if out is None else f'--out {out}: {exc}')
        return 1
    except backends.WorkerLost as exc:
        saved = out.is_file() and out.stat().st_mtime >= started   # this run saved it
        error('train_agent', f'{exc}; ' + (f'`--resume {out}` goes on from the table saved '
                                           'last' if saved else f'nothing was saved to {out}'))
        return 1
    conv = result.metadata.get('convergence', {})
    print(f'train_agent: {result.episodes_done} episodes, '
          f'{conv.get("pairs_converged", 0)}/{conv.get("pairs_visited", 0)} pairs converged, '
          f'table {os.fspath(out)}')
    return 0


def _given(value: int | None, default: int) -> int:
    """A command-line count, the config's where it is not given (0 stays 0, and
    ``TrainingOptions`` refuses it)."""
    return default if value is None else value


def _warn_replaced(out: Path, resume: Path | None) -> None:
    """Say, before the first episode, that the run replaces the table at ``out`` with its
    first save (after ``--save-every`` batches: an earlier interruption leaves it)."""
    if not Path(out).is_file() or (resume is not None and Path(resume).resolve()
                                   == Path(out).resolve()):
        return
    try:
        episodes = f"its table of {load_qtable(out).metadata.get('episodes', '?')} episodes"
    except (QTableError, OSError, ValueError):
        episodes = 'the file there'
    warning('train_agent',
            f'--out {out}: the run replaces {episodes} with its first save '
            f'(--resume {out} goes on training it instead)')


def _not_shipped(default: Path) -> Path:
    """``default``, the output a run without ``--out`` would write, unless it is the
    package's shipped tables (``ftc_ros/data``), which only an explicit ``--out`` replaces.

    Raises:
        ConfigError: It is: a plain ``train_agent`` would train over the shipped table.
    """
    if Path(default).resolve() == DATA_DIR.resolve() or \
            Path(default).resolve().parent == DATA_DIR.resolve():
        raise ConfigError(f'--out not given: the default is the shipped {default} (the '
                          "--resume file, else the config's table_path), which the run would "
                          f'replace; give --out PATH (--out {default} to replace it)')
    return Path(default)


def _training_scenario(book, given: str | None, config):
    """The scenario to train on: ``--scenario``, else the agent config's
    ``training.scenario`` (an unknown one named by the key that gave it)."""
    if given is None and config.scenario not in book.scenarios:
        raise ConfigError(f'{config.path}: training.scenario: unknown scenario '
                          f'{config.scenario!r} in {book.path}; known: '
                          f'{", ".join(book.scenarios)}')
    return book.get(given or config.scenario)


def _main_uncoordinated(args, backend: backends.Backend) -> int:
    if args.resume is not None:
        error('train_agent', '--resume is not supported with --uncoordinated')
        return 2
    try:
        config = load_agent_config(args.config)
        book = load_scenarios(args.scenarios_file)
        scenario = _training_scenario(book, args.scenario, config)
        out = args.out or _not_shipped(DATA_DIR)
        seed = config.seed if args.seed is None else int(args.seed)
        options = TrainingOptions(_given(args.episodes, config.episodes), seed,
                                  _given(args.workers, config.workers), out=out,
                                  progress=not args.no_progress, backend=backend,
                                  scenario=scenario, book=book, save_every=args.save_every)
        make_folder(out, f'--out {out}')     # once the options are known to be good
        for path in table_paths(out).values():
            check_output_file(path, f'--out {out}: {path.name}', QTABLE_FILE)
        locks = [hold_file(path, '--out', 'another train_agent')
                 for path in table_paths(out).values()]
        with contextlib.ExitStack() as held:
            for lock in locks:
                held.enter_context(lock)
            tables, meta = train_uncoordinated(config, options)
    except (ConfigError, FileNotFoundError, ValueError, backends.BackendError) as exc:
        error('train_agent', str(exc))
        return 2
    except OSError as exc:
        error('train_agent', f'--out {out}: {exc}')
        return 1
    except backends.WorkerLost as exc:
        error('train_agent', f'{exc}; the tables saved last stay in {out}')
        return 1
    for kind, path in table_paths(out).items():
        conv = tables[kind].convergence_report(config.window).as_dict()
        print(f'train_agent --uncoordinated: {meta.get("episodes")} episodes, sub-agent '
              f'{kind}: {conv.get("pairs_converged", 0)}/{conv.get("pairs_visited", 0)} '
              f'pairs converged, table {os.fspath(path)}')
    return 0


@stops_on_ctrl_c('inspect_table')
def inspect_main(argv: Sequence[str] | None = None) -> int:
    """``inspect_table``: a Q-table's evidence and values by density bin (read only)."""
    parser = argparse.ArgumentParser(
        prog='inspect_table',
        description="what a Q-table holds: its states and tried pairs, how often each pair "
                    "was tried, and per density bin the mean Q, the pairs whose Q is 0 and "
                    "the states whose greedy choice is hold")
    parser.add_argument('--table', type=Path, default=None,
                        help="the table file (default: the agent config's, the shipped one)")
    parser.add_argument('--config', type=Path, default=None,
                        help='agent.yaml whose table_path is the default (default shipped)')
    args = parser.parse_args(argv)
    try:
        config = load_agent_config(args.config)
        loaded = load_config_table(config, args.table, check_spec=False)
        path = args.table or config.resolved_table_path()
    except (ConfigError, QTableError, FileNotFoundError) as exc:
        error('inspect_table', str(exc))
        return 2
    print(f'table: {os.fspath(path)}')
    print(format_summary(summarise(loaded.table)))
    return 0


if __name__ == '__main__':
    sys.exit(main())
