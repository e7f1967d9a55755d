"""``learning_curve``: the coordinated agent on the corridor after each training budget.

    learning_curve --out runs/curve --preset coarse --preset paper --budgets 0 20 40 80
                   [--pretrain-episodes 40] [--eval-scenario high_incident] [--eval-seeds 1-4]

For each state-bin preset (``config/state_bins.yaml``) the table ``OUT/<preset>/table_<b>.npz``
of budget b (episodes of ``--train-scenario``, the corridor by default) is trained on from
the one of the budget before it; budget 0 is the table after ``--pretrain-episodes`` on
``--pretrain-scenario`` (the single section), or an empty one. Every table is then run
greedy on each evaluation scenario and seed beside no control on the same seeds (common
random numbers), and the paired change of TTS (%) and of the complete cohort's T_t (min)
is reported with its 95 % interval. Tables and runs are kept under OUT, so an interrupted
curve resumes where it stopped. ``OUT/inputs.json`` records what the tables and runs were
made from (the digests of the config files, the training seed and the pre-training), and a
resume with other inputs is refused, so a folder never mixes tables or runs of two
configurations. Writes ``OUT/curve.json``, ``OUT/curve.md`` (also printed) and
``OUT/curve.png``. See docs/AGENT.md ("The learning curve").
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import dataclasses
import json
from pathlib import Path
import sys

import numpy as np

from ftc_contracts.config import ConfigError, config_path
from ftc_contracts.console import error, warning
from ftc_contracts.control import NoControl
from ftc_contracts.files import hold_file, make_folder, write_text_atomic
from ftc_contracts.processes import WorkerLost, spawn_pool, stops_on_ctrl_c
from ftc_ros.agent.config import AgentConfig, load_agent_config, load_state_bin_presets
from ftc_ros.baselines.feedback_config import load_fallback
from ftc_ros.agent.controller import QLearningController
from ftc_ros.agent.qlearning import QAgent, QTable
from ftc_ros.agent.qtable_io import QTableError, load_qtable, save_qtable
from ftc_ros.training.coordinated import train
from ftc_ros.training.loop import TrainingOptions
from ftc_eval.harness import EVAL_VERSION, common_digests, file_digest
from sim_ros.runner import RunSetup, run
from sim_ros.scenario import load_scenarios, realise

from .cli import parse_seeds
from .report import mean_ci

#: What each evaluation run keeps of its metrics.
KEPT = ('tts_veh_h', 'travel_time_min', 'delay_veh_h', 'stops', 'queue_stops', 'completed',
        'unfinished', 'teleports')


@dataclasses.dataclass(frozen=True)
class CurvePoint:
    """The paired change of one preset after one budget on one scenario.

    Attributes:
        preset: State-bin preset.
        budget: Training episodes on the training scenario (after the pre-training).
        scenario: Evaluation scenario.
        seeds: Seeds paired.
        tts_change_pct: Mean, 95 % half-width of (TTS - TTS_none) / TTS_none, %.
        tt_change_min: Mean, 95 % half-width of T_t - T_t_none, min.
        states: States the table has visited.
    """

    preset: str
    budget: int
    scenario: str
    seeds: tuple[int, ...]
    tts_change_pct: tuple[float, float]
    tt_change_min: tuple[float, float]
    states: int


def preset_config(preset: str, config_path: Path | None = None,
                  presets_path: Path | None = None) -> AgentConfig:
    """The agent config of ``config_path`` with the state bins of ``preset``."""
    presets = load_state_bin_presets(presets_path)
    if preset not in presets:
        raise ConfigError(f'--preset: unknown preset {preset!r}; known: {", ".join(presets)}')
    return dataclasses.replace(load_agent_config(config_path), state_bins=presets[preset])


def curve_inputs(config_file: Path | None, scenarios_file: Path | None, *, seed: int,
                 pretrain_scenario: str, pretrain_episodes: int,
                 train_scenario: str, feedback_file: Path | None = None) -> dict:
    """What a curve folder's tables and runs are made from: the evaluation's record version,
    the sha256 of every config file they read (agent.yaml or ``config_file``,
    state_bins.yaml, scenarios.yaml or ``scenarios_file``, demand.yaml, networks.yaml, the
    cycle model file where the settings read one, and feedback.yaml or ``feedback_file``
    when the agent falls back on the law), the
    training seed and the pre-training.  The budgets, presets and evaluation seeds are not
    in it: a resume may add to them."""
    files = common_digests(scenarios_file, load_scenarios(scenarios_file))
    files['agent.yaml'] = file_digest(Path(config_file) if config_file is not None
                                       else config_path('agent.yaml'))
    files['state_bins.yaml'] = file_digest(config_path('state_bins.yaml'))
    if load_agent_config(config_file).fallback != 'none':
        files['feedback.yaml'] = file_digest(Path(feedback_file) if feedback_file is not None
                                             else config_path('feedback.yaml'))
    return dict(version=EVAL_VERSION, files=dict(sorted(files.items())), seed=int(seed),
                pretrain_scenario=pretrain_scenario, pretrain_episodes=int(pretrain_episodes),
                train_scenario=train_scenario)


def _flat(inputs: dict) -> dict:
    """``inputs`` with its ``files`` digests as top-level ``files.<name>`` keys."""
    files = inputs.get('files')
    out = {k: v for k, v in inputs.items() if k != 'files'}
    out.update({f'files.{k}': v for k, v in (files if isinstance(files, dict) else {}).items()})
    return out


def claim_folder(out: Path, inputs: dict) -> None:
    """Record ``inputs`` in ``out/inputs.json``, or check them against the recorded ones.

    Raises:
        ConfigError: The folder holds tables or runs made with other inputs (the message
            names them), or tables or runs but no ``inputs.json``, or its ``inputs.json`` is
            unreadable.  Nothing in the folder is changed then.  An ``inputs.json`` alone (a
            curve stopped before its first table) is replaced.
    """
    path = out / 'inputs.json'
    made = any(out.glob('*/table_*.npz')) or any(out.glob('runs/*.json'))
    if path.is_file() and made:
        try:
            saved = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ConfigError(f'{path}: unreadable ({exc})') from exc
        if saved != inputs:
            a, b = _flat(saved if isinstance(saved, dict) else {}), _flat(inputs)
            changed = sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))
            raise ConfigError(f'{path}: this folder holds tables and runs made from other '
                              f'inputs (changed: {", ".join(changed)}); use another --out')
        return
    if made:        # (a curve stopped before its first table: its inputs.json is replaced)
        raise ConfigError(f'{out}: holds tables or runs but no inputs.json, so what they were '
                          'made from is unknown; use another --out')
    make_folder(out, f'--out {out}')
    write_text_atomic(path, json.dumps(inputs, indent=1) + '\n')


def _table_at(path: Path, config: AgentConfig) -> tuple[QTable, int, dict] | None:
    """(table, episodes, metadata) saved at ``path``, or None when there is none yet."""
    if not path.is_file():
        return None
    loaded = load_qtable(path, expected_spec=config.spec())
    return loaded.table, int(loaded.metadata.get('episodes', 0)), dict(loaded.metadata)


def train_budgets(config: AgentConfig, folder: Path, budgets: Sequence[int], *, seed: int,
                  workers: int, train_scenario, pretrain_scenario, pretrain_episodes: int,
                  book, progress: bool = False) -> dict[int, Path]:
    """Train (or resume) the table of every budget; returns budget -> table path.

    Budget b's table is trained from b_prev's for b - b_prev episodes of
    ``train_scenario``; the metadata's ``episodes`` counts the training scenario's episodes
    only (the pre-training is in ``pretrain_episodes``).
    """
    folder.mkdir(parents=True, exist_ok=True)
    paths: dict[int, Path] = {}
    base = folder / 'table_pretrained.npz'
    have = _table_at(base, config)
    if have is None and pretrain_episodes == 0:   # no pre-training: an empty table
        save_qtable(base, QTable(config.spec(), config.gamma, config.tolerance),
                    dict(episodes=0, seed=int(seed)))
    elif have is None or have[1] < pretrain_episodes:
        table, done, prior = have if have is not None else (None, 0, {})
        train(config, TrainingOptions(pretrain_episodes - done, seed, workers,
                                      scenario=pretrain_scenario, book=book, out=base,
                                      progress=progress),
              table=table, episodes_done=done, prior=prior)
    previous, prev_budget = base, 0
    for b in sorted(set(budgets)):
        path = folder / f'table_{b}.npz'
        have = _table_at(path, config)
        if have is None or have[2].get('corridor_episodes', -1) < b:
            if have is not None:   # an interrupted budget: its last saved batch
                table, done_here, prior = have
            else:
                table, _, prior = _table_at(previous, config)
                done_here = prev_budget
            if b > done_here:
                # saved after every batch (metadata 'episodes': the training scenario's)
                result = train(config, TrainingOptions(
                    b - done_here, seed + 1000, workers, scenario=train_scenario, book=book,
                    out=path, progress=progress), table=table, episodes_done=done_here,
                    prior=prior)
                table, meta = result.table, dict(result.metadata)
            else:
                meta = dict(prior)
            meta.update(corridor_episodes=int(b), pretrain_episodes=int(pretrain_episodes),
                        train_scenario=train_scenario.name,
                        pretrain_scenario=pretrain_scenario.name)
            save_qtable(path, table, meta)
        paths[b] = path
        previous, prev_budget = path, b
    return paths


def _eval_run(job: tuple) -> dict:
    """One greedy evaluation run (a picklable top-level function for the workers)."""
    scenario, seed, table_path, config, scenarios_file, feedback_file = job
    book = load_scenarios(scenarios_file)
    plan = realise(book.get(scenario), seed)
    if table_path is None:
        controller = NoControl()
    else:
        loaded = load_qtable(table_path, expected_spec=config.spec())
        controller = QLearningController(QAgent(loaded.table, np.random.default_rng(0)),
                                         config, fallback=load_fallback(config, feedback_file))
    result = run(RunSetup(plan, book), controller)
    metrics = result.metrics.as_dict()
    return {k: metrics[k] for k in KEPT}


def evaluate_tables(jobs: dict[Path, tuple], workers: int) -> dict[Path, dict]:
    """Run the jobs whose record file is missing; returns record file -> record."""
    todo = {p: job for p, job in jobs.items() if not p.is_file()}
    if todo:
        with spawn_pool(max(1, workers), lost='an evaluation worker process died (killed, or '
                        'a SUMO crash); the same command goes on from the runs written') as pool:
            futures = {pool.submit(_eval_run, job): p for p, job in todo.items()}
            for fut in futures:
                path = futures[fut]
                record = fut.result()      # a dead worker: WorkerLost, the records written stay
                path.parent.mkdir(parents=True, exist_ok=True)
                write_text_atomic(path, json.dumps(record, indent=1))
                print(f'# {path.name}: TTS {record["tts_veh_h"]:.1f} veh-h, T_t '
                      f'{record["travel_time_min"]:.2f} min', file=sys.stderr, flush=True)
    out = {}
    for p in jobs:
        try:
            out[p] = json.loads(p.read_text())
        except (OSError, ValueError) as exc:   # a record damaged since it was written
            raise ConfigError(f'{p}: unreadable ({exc}): remove it and the same command '
                              'runs it again') from None
    return out


def paired(records: dict[int, dict], none: dict[int, dict]) -> tuple[tuple, tuple]:
    """(mean, half-width) of the TTS change in % and of the T_t change in min."""
    seeds = sorted(set(records) & set(none))
    tts = [100.0 * (records[s]['tts_veh_h'] - none[s]['tts_veh_h']) / none[s]['tts_veh_h']
           for s in seeds]
    tt = [records[s]['travel_time_min'] - none[s]['travel_time_min'] for s in seeds]
    m1, h1, _ = mean_ci(tts)
    m2, h2, _ = mean_ci(tt)
    return (m1, h1), (m2, h2)


def curve_markdown(points: Sequence[CurvePoint]) -> str:
    lines = ['| preset | corridor episodes | scenario | seeds | states visited | '
             'TTS change (%) | T_t change (min) |', '|---|---:|---|---:|---:|---:|---:|']
    for p in points:
        lines.append(f'| {p.preset} | {p.budget} | {p.scenario} | {len(p.seeds)} | '
                     f'{p.states} | {p.tts_change_pct[0]:+.1f} ± {p.tts_change_pct[1]:.1f} | '
                     f'{p.tt_change_min[0]:+.2f} ± {p.tt_change_min[1]:.2f} |')
    return '\n'.join(lines)


def plot_curve(points: Sequence[CurvePoint], path: Path) -> Path:
    """TTS and T_t change against the budget, one line per preset, a column per scenario."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    scenarios = list(dict.fromkeys(p.scenario for p in points))
    fig, axes = plt.subplots(2, len(scenarios), figsize=(5 * len(scenarios), 6),
                             squeeze=False, sharex=True)
    for col, sc in enumerate(scenarios):
        for preset in dict.fromkeys(p.preset for p in points):
            pts = sorted((p for p in points if p.scenario == sc and p.preset == preset),
                         key=lambda p: p.budget)
            x = [p.budget for p in pts]
            for row, attr in enumerate(('tts_change_pct', 'tt_change_min')):
                vals = [getattr(p, attr) for p in pts]
                axes[row][col].errorbar(x, [v[0] for v in vals],
                                        yerr=[0 if np.isnan(v[1]) else v[1] for v in vals],
                                        marker='o', capsize=3, label=preset)
        axes[0][col].set_title(sc)
        axes[0][col].set_ylabel('TTS vs no control (%)')
        axes[1][col].set_ylabel('T_t vs no control (min)')
        axes[1][col].set_xlabel('corridor training episodes')
        for row in range(2):
            axes[row][col].axhline(0, color='grey', lw=0.8)
            axes[row][col].grid(alpha=0.3)
        axes[0][col].legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


@stops_on_ctrl_c('learning_curve')
def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='learning_curve', description=__doc__.splitlines()[0],
                                allow_abbrev=False)   # --scenario is not --scenarios-file
    p.add_argument('--out', type=Path, required=True, help='folder of the tables and runs')
    p.add_argument('--preset', action='append',
                   help='state-bin preset of config/state_bins.yaml (repeat; default coarse)')
    p.add_argument('--budgets', type=int, nargs='+', default=[0, 20, 40],
                   help='training episodes on --train-scenario (default 0 20 40)')
    p.add_argument('--pretrain-episodes', type=int, default=0,
                   help='episodes on --pretrain-scenario before budget 0 (default 0)')
    p.add_argument('--train-scenario', default='corridor_training')
    p.add_argument('--pretrain-scenario', default='training')
    p.add_argument('--eval-scenario', action='append',
                   help='evaluation scenario (repeat; default high_incident)')
    p.add_argument('--eval-seeds', default='1-4', help="e.g. '1-4' (default)")
    p.add_argument('--seed', type=int, default=1, help='training seed (default 1)')
    p.add_argument('--workers', type=int, default=2, help='processes, one SUMO each')
    p.add_argument('--config', type=Path, default=None, help='agent.yaml (default shipped)')
    p.add_argument('--scenarios-file', type=Path, default=None)
    p.add_argument('--feedback-config', type=Path, default=None,
                   help='feedback.yaml of the law the agent falls back on (default '
                        'shipped; unused where agent.fallback is none)')
    p.add_argument('--no-progress', action='store_true')
    args = p.parse_args(argv)
    if any(b < 0 for b in args.budgets) or args.pretrain_episodes < 0 or args.workers < 1:
        p.error('--budgets and --pretrain-episodes must be >= 0, --workers >= 1')
    try:
        seeds = parse_seeds(args.eval_seeds)
    except ValueError as exc:
        p.error(f'--eval-seeds: {exc}')
    try:
        book = load_scenarios(args.scenarios_file)
        scenarios = args.eval_scenario or ['high_incident']
        for name in scenarios + [args.train_scenario, args.pretrain_scenario]:
            book.get(name)
        configs = {pr: preset_config(pr, args.config) for pr in (args.preset or ['coarse'])}
        for config in configs.values():   # a malformed law before the training, not after
            load_fallback(config, args.feedback_config)
        for pr, config in configs.items():
            if config.deploy_min_visits > 0:   # a young table's choices are seldom deployed
                warning('learning_curve',
                        f"preset {pr}: the deployment takes a table's choice only where the "
                        f'pair was tried {config.deploy_min_visits} times ({config.path}: '
                        'deploy_min_visits), which a young table seldom has: the curve then '
                        'measures the fallback more than the table (docs/AGENT.md: the curve '
                        'runs config/agent_paper.yaml, greedy on the table)')
        # two curves in one folder would train and evaluate over each other's tables
        curve_lock = hold_file(args.out, '--out', 'another learning_curve',  # noqa: F841
                               folder=True)
        claim_folder(args.out, curve_inputs(
            args.config, args.scenarios_file, seed=args.seed,
            pretrain_scenario=args.pretrain_scenario,
            pretrain_episodes=args.pretrain_episodes, train_scenario=args.train_scenario,
            feedback_file=args.feedback_config))
        points, jobs, tables = [], {}, {}
        for pr, config in configs.items():
            tables[pr] = train_budgets(
                config, args.out / pr, args.budgets, seed=args.seed, workers=args.workers,
                train_scenario=book.get(args.train_scenario),
                pretrain_scenario=book.get(args.pretrain_scenario),
                pretrain_episodes=args.pretrain_episodes, book=book,
                progress=not args.no_progress)
        runs = args.out / 'runs'
        for sc in scenarios:
            for s in seeds:
                jobs[runs / f'none_{sc}_s{s}.json'] = (sc, s, None, None, args.scenarios_file,
                                                       None)
                for pr, by_budget in tables.items():
                    for b, path in by_budget.items():
                        jobs[runs / f'{pr}_b{b}_{sc}_s{s}.json'] = (
                            sc, s, path, configs[pr], args.scenarios_file,
                            args.feedback_config)
        records = evaluate_tables(jobs, args.workers)
    except (ConfigError, QTableError, FileNotFoundError, ValueError) as exc:
        error('learning_curve', str(exc))
        return 2
    except WorkerLost as exc:     # a training's or an evaluation's
        error('learning_curve', str(exc))
        return 1
    for sc in scenarios:
        none = {s: records[runs / f'none_{sc}_s{s}.json'] for s in seeds}
        for pr, by_budget in tables.items():
            for b, path in sorted(by_budget.items()):
                mine = {s: records[runs / f'{pr}_b{b}_{sc}_s{s}.json'] for s in seeds}
                tts, tt = paired(mine, none)
                states = len(load_qtable(path, expected_spec=configs[pr].spec()).table)
                points.append(CurvePoint(pr, b, sc, tuple(seeds), tts, tt, states))
    table = curve_markdown(points)
    print(table)
    write_text_atomic(args.out / 'curve.md', table + '\n')
    write_text_atomic(args.out / 'curve.json', json.dumps(
        [dataclasses.asdict(p) for p in points], indent=1))
    print(f'# figure: {plot_curve(points, args.out / "curve.png")}', file=sys.stderr)
    return 0
