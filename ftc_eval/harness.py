"""Run scenarios x controllers x seeds in worker processes, cached and resumable.

* Every run is a :class:`RunSpec` (scenario, controller, seed, optional duration and warm-up
  overrides).  Its **config hash** (:func:`run_key`) covers the spec, the scenario as the
  book defines it, the simulation settings, the demand and network config files (and a
  scenario's field-data demand source, its files and options), the controller's own inputs
  (its Q-table files or ``config/feedback.yaml``) and
  :data:`EVAL_VERSION`; a finished run is cached as ``<cache>/<hash>.json`` (written
  atomically), so an interrupted evaluation picks up where it stopped and a changed input
  reruns only what it touches.  Failed runs are not cached.  The code is not in the hash:
  after changing a controller's or the simulator's code, run with ``--no-cache`` (or bump
  :data:`EVAL_VERSION`).
* Common random numbers: the seed alone fixes the demand draw, the incident draw and
  SUMO's seed (``sim_ros.runner``), and every controller is run with the same seeds.
* Runs go to the project's spawn pool (:func:`ftc_contracts.processes.spawn_pool`: one
  libsumo per process, a fresh process per run).  A Python exception inside a run is
  caught in the worker and reported with its seed; a worker that dies (a SUMO crash)
  breaks the pool, and the runs lost with it are retried once in a fresh pool and then
  reported as failed.
* With a Ray backend (:mod:`ftc_ros.backends`) the same runs are Ray tasks, ``workers`` in
  flight, a fresh worker process each; Ray retries a run whose process died, and a run
  lost on every attempt is reported as failed.  The records, the cache and the progress
  are the same on either backend.
* Bad input (an unknown scenario or controller, a missing or mismatched Q-table, a broken
  feedback config) raises :class:`EvaluationError` before any run starts: each controller
  factory is called once in the parent.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
import concurrent.futures as cf
import dataclasses
from dataclasses import dataclass
import hashlib
import json
import math
import os
from pathlib import Path
import time
import traceback

from arterial_ros.cycle_models import cycle_model_file
from ftc_contracts.config import ConfigError, config_path
from ftc_contracts.console import warning
from ftc_contracts.control import check_controllable
from ftc_contracts.files import write_text_atomic
from ftc_contracts.processes import spawn_pool
from ftc_ros.agent.config import load_agent_config
from ftc_ros.backends import LOCAL, Backend, WorkerLost, ray_tasks
from ftc_ros.baselines.feedback_config import law_constants
from ftc_ros.baselines.uncoordinated import table_paths
from ftc_ros.registry import CONTROLLERS, with_configs
from sim_ros.demand import check_table_covers
from sim_ros.network.spec import load_network_spec
from sim_ros.runner import RunSetup, run
from sim_ros.scenario import PAPER_SCENARIOS, load_scenarios, realise
from sim_ros.sumo_seam import seed_problem

#: Bump when the record layout or the way a run is made changes (invalidates the cache).
#: 2 (2026-12-13): freeway-entry vehicles enter along the insertion stretch, and T_t counts
#: from its end (sim_ros.demand.FREEWAY_ENTRY_DEPART_POS, Trip.enter_s).
#: 3: every vehicle counted: the cohort of the measurement window (cool-down), TTS, delay,
#: queue-style stops, teleports, and the speed field of the time-space diagram.
#: 4: a new signal plan starts at the running plan's cycle boundary (no green cut short).
EVAL_VERSION = 4
#: The metrics' definition where a run's cohort is incomplete (unfinished > 0), in the record
#: as ``metrics_version``: 2: the vehicles still waiting to enter count in TTS and delay,
#: and a vehicle under way has its delay timed as a finished trip's.  A record of an earlier
#: version with an incomplete cohort is run again; one with a complete cohort (every record
#: of docs/results) means the same under both and is kept (unlike an EVAL_VERSION bump).
METRICS_VERSION = 2
#: The paper's four evaluation scenarios.
DEFAULT_SCENARIOS = PAPER_SCENARIOS
#: The five controllers compared (ftc_ros.registry.CONTROLLERS names).
DEFAULT_CONTROLLERS = ('none', 'feedback', 'ql_uncoordinated', 'ql_coordinated', 'alinea')
#: Config files whose content every run depends on (sim_ros/config/ or config/).
_COMMON_FILES = ('scenarios.yaml', 'demand.yaml', 'networks.yaml')


class EvaluationError(ValueError):
    """Bad input to an evaluation (detected before any run starts)."""


@dataclass(frozen=True)
class RunSpec:
    """One run: scenario name, controller name, seed, and test-only time overrides (s)."""

    scenario: str
    controller: str
    seed: int
    duration_s: float | None = None
    warmup_s: float | None = None

    def __post_init__(self):
        """Normalised, so that 720 and 720.0 give the same config hash, and checked.

        Raises:
            EvaluationError: A seed outside SUMO's range, or an override that no run could
                use (:func:`check_times`).
        """
        object.__setattr__(self, 'seed', int(self.seed))
        problem = seed_problem(self.seed)
        if problem is not None:
            raise EvaluationError(f'seed {problem}')
        for name in ('duration_s', 'warmup_s'):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, float(value))
        check_times(self.duration_s, self.warmup_s, {})


def check_times(duration_s: float | None, warmup_s: float | None, scenarios: Mapping) -> None:
    """Refuse time overrides that no run could use: a duration below 1 s or not finite, a
    warm-up below 0 or not finite, and a warm-up (given or the scenario's) not below the
    duration (given or the scenario's) of each scenario (``scenarios``: name -> Scenario).

    Raises:
        EvaluationError: Naming the option (``evaluate``'s ``--duration-override`` and
            ``--warmup-override``, ``RunSpec.duration_s`` and ``warmup_s``).
    """
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s >= 1):
        raise EvaluationError(f'--duration-override must be a number of seconds >= 1, got '
                              f'{duration_s}')
    if warmup_s is not None and not (math.isfinite(warmup_s) and warmup_s >= 0):
        raise EvaluationError(f'--warmup-override must be a number of seconds >= 0, got '
                              f'{warmup_s}')
    for name, sc in scenarios.items():
        duration = sc.duration_s if duration_s is None else duration_s
        warmup = sc.warmup_s if warmup_s is None else warmup_s
        if warmup >= duration:   # no cohort: every run would be cached with no trip
            raise EvaluationError(f'{name}: a warm-up of {warmup:g} s is not below a duration '
                                  f'of {duration:g} s (--warmup-override, --duration-override)')


def default_cache_dir() -> Path:
    """``$FTC_EVAL_CACHE`` or ``~/.cache/ftc_ros/evaluation``."""
    env = os.environ.get('FTC_EVAL_CACHE')
    return Path(env) if env else Path.home() / '.cache' / 'ftc_ros' / 'evaluation'


def file_digest(path: Path) -> str:
    h = hashlib.sha256()
    h.update(path.read_bytes())
    return h.hexdigest()


def law_constants_digest(agent_config: Path | None = None) -> str:
    """The sha256 of the constants the feedback laws read from ``config/agent.yaml`` (or
    ``agent_config``): the bottleneck capacities, the capacity drop, the free-flow speed and
    the fundamental diagram (``ftc_ros.baselines.feedback_config``)."""
    values = law_constants(load_agent_config(agent_config))
    return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()


def controller_inputs(name: str, agent_config: Path | None = None,
                      feedback_config: Path | None = None) -> dict[str, str]:
    """Files a controller reads, as {file name: sha256}: its tables or its config.

    ``agent_config`` and ``feedback_config`` stand for ``config/agent.yaml`` and
    ``config/feedback.yaml`` (:func:`ftc_ros.registry.with_configs`); each is keyed under
    the shipped file's name, so a copy with the same bytes gives the shipped file's runs. The
    feedback laws are keyed on the constants they read from the agent config, not on its
    bytes (an edit to the agents' part of it leaves the laws' runs as they are)."""
    law_path = Path(feedback_config) if feedback_config is not None \
        else config_path('feedback.yaml')
    if name in ('feedback', 'alinea'):
        return {'feedback.yaml': file_digest(law_path),
                'agent.yaml (the laws\' constants)': law_constants_digest(agent_config)}
    if not name.startswith('ql_'):
        return {}
    agent_path = Path(agent_config) if agent_config is not None else config_path('agent.yaml')
    config = load_agent_config(agent_config)
    paths = [config.resolved_table_path()] if name == 'ql_coordinated' \
        else list(table_paths().values())
    digests = {p.name: file_digest(p) for p in paths if p.is_file()}
    if config.fallback != 'none' and law_path.is_file():   # the law it falls back on
        digests['feedback.yaml'] = file_digest(law_path)
    if agent_path.is_file():
        digests['agent.yaml'] = file_digest(agent_path)
    return dict(sorted(digests.items()))


def plan_for(spec: RunSpec, book):
    """The RunPlan of ``spec`` (scenario from ``book``, overrides applied)."""
    sc = book.get(spec.scenario)
    changes = {}
    if spec.duration_s is not None:
        changes['duration_s'] = float(spec.duration_s)
    if spec.warmup_s is not None:
        changes['warmup_s'] = float(spec.warmup_s)
    if changes:
        sc = dataclasses.replace(sc, **changes)
    return realise(sc, spec.seed)


def _without_unset(value):
    """``value`` with the None entries of its dicts left out, recursively: an optional
    setting left unset does not change the key of a run made before it existed."""
    if isinstance(value, dict):
        return {k: _without_unset(v) for k, v in value.items() if v is not None}
    return value


def run_key(spec: RunSpec, book, inputs: Mapping[str, str],
            common: Mapping[str, str]) -> str:
    """Config hash of a run (hex sha256, 24 characters); see the module docstring."""
    plan = plan_for(spec, book)
    blob = dict(version=EVAL_VERSION, spec=dataclasses.asdict(spec),
                scenario=dataclasses.asdict(plan.scenario),
                settings=_without_unset(dataclasses.asdict(book.settings)),
                controller_inputs=dict(inputs),
                config_files=dict(common))
    source = book.demand_sources.get(spec.scenario)
    if source is not None:   # field data: its files' contents and the import options
        blob['demand_source'] = demand_source_digests(source)
    text = json.dumps(blob, sort_keys=True, default=str)
    return hashlib.sha256(text.encode('utf-8')).hexdigest()[:24]


def demand_source_digests(source) -> dict:
    """A scenario's field-data demand source (``sim_ros.field_data``) as data for the config
    hash: the sha256 of each of its files and its import options."""
    return dict(files=[file_digest(p) if p is not None else None for p in source.paths()],
                options=dataclasses.asdict(source.options))


def common_digests(scenarios_file: Path | None = None, book=None) -> dict[str, str]:
    """Digests of the shared config files (``scenarios_file`` in place of the shipped
    ``scenarios.yaml`` when given, ``book``'s networks file in place of ``networks.yaml``),
    and of the cycle model file where ``book``'s settings read one (``cycle_model:
    calibrated``; the paper's model reads none, so the keys of its runs stay as they
    were)."""
    paths = {n: config_path(n) for n in _COMMON_FILES}
    if scenarios_file is not None:
        paths['scenarios.yaml'] = Path(scenarios_file)
    if book is not None and book.networks_file is not None:
        paths['networks.yaml'] = book.networks_file
    model = cycle_model_file(book.settings.cycle_model) if book is not None else None
    if model is not None:
        paths[model.name] = model
    return {n: file_digest(p) for n, p in paths.items() if p.is_file()}


def source_files(book, scenario: str) -> dict[str, str]:
    """The files of ``scenario``'s demand source (a demand file, field data), as {path:
    sha256}; {} for the shipped demand table (in :func:`common_digests`)."""
    source = book.demand_sources.get(scenario)
    if source is None:
        return {}
    return {str(p): file_digest(p) if p.is_file() else 'missing' for p in source.paths()
            if p is not None}


def check_inputs(scenarios: Sequence[str], controllers: Sequence[str], book,
                 registry: Mapping[str, Callable]) -> None:
    """Raise :class:`EvaluationError` for an unknown scenario/controller or a factory that
    fails (a missing Q-table, a bad config), before any run."""
    controlled = [c for c in controllers if c != 'none']
    for name in scenarios:
        try:
            scenario = book.get(name)
            spec = load_network_spec(scenario.network, book.networks_file)
            # its demand against its network: a missing row, a flow for a ramp it has not
            check_table_covers(RunSetup(realise(scenario, 1), book).demand_table(), spec)
            if controlled and spec.freeway is not None:   # each controlled run would fail
                check_controllable(book.settings.control_period_s, book.settings.meter_green_s,
                                   spec.freeway.speed_limit_kmh)
        except (KeyError, ValueError) as exc:
            raise EvaluationError(f'--scenario {name}: {exc}') from exc
    for name in controllers:
        if name not in registry:
            raise EvaluationError(f'--controller: unknown controller {name!r}; known: '
                                  f'{", ".join(registry)}')
        try:
            registry[name]()
        except (ValueError, FileNotFoundError, OSError) as exc:
            raise EvaluationError(f'--controller {name}: {exc}') from exc


# -- One run (in a worker process) ------------------------------------------------------------

def execute(spec: RunSpec, key: str, registry: Mapping[str, Callable] | None = None,
            scenarios_file: Path | None = None) -> dict:
    """Run ``spec`` in this process; the record (never raises for a failed run).

    ``scenarios_file`` replaces the shipped ``scenarios.yaml`` (settings and scenarios)."""
    started = time.monotonic()
    record = dict(key=key, scenario=spec.scenario, controller=spec.controller, seed=spec.seed,
                  duration_s=spec.duration_s, warmup_s=spec.warmup_s)
    try:
        registry = CONTROLLERS if registry is None else registry
        book = load_scenarios(scenarios_file)
        plan = plan_for(spec, book)
        controller = registry[spec.controller]()
        result = run(RunSetup(plan, book), controller)
        metrics = result.metrics.as_dict()
        density = metrics.pop('density_series')
        record.update(
            status='ok', metrics=metrics, metrics_version=METRICS_VERSION,
            density_series={str(k): [[float(t), float(v)] for t, v in series]
                            for k, series in density.items()},
            demand_factor=plan.demand_factor,
            incident=None if plan.incident is None else [plan.incident.start_s,
                                                         plan.incident.end_s],
            warmup_s_used=plan.scenario.warmup_s, duration_s_used=plan.scenario.duration_s,
            end_s=result.end_s, peak_vehicles=result.peak_vehicles,
            pending_at_end=result.pending_at_end,
            speed_field=result.speed_field.as_dict() if result.speed_field else None,
            queue_series=result.queue_series)
    except Exception as exc:  # noqa: BLE001 - a failed run is reported, not raised
        record.update(status='failed', error=f'{type(exc).__name__}: {exc}',
                      traceback=traceback.format_exc(limit=8))
    record['wall_s'] = round(time.monotonic() - started, 2)
    return record


def _execute_packed(args) -> dict:
    return execute(*args)


# -- Cache -------------------------------------------------------------------------------------

def is_run_key(name: str) -> bool:
    """Whether ``name`` is a run key (:func:`run_key`: 24 hex digits), as a record's file
    is named."""
    return len(name) == 24 and all(c in '0123456789abcdef' for c in name)


def cache_read(cache_dir: Path, key: str, spec: RunSpec | None = None) -> dict | None:
    """A cached successful record of run ``key`` (of ``spec``, when given), or None: missing,
    of the old metrics (:func:`usable`), or damaged (:func:`damage`: said on stderr, naming
    the file), so the run is made again."""
    path = cache_dir / f'{key}.json'
    try:
        record = json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        why = f'cannot be read as JSON ({type(exc).__name__}: {exc})'
    else:
        why = damage(record, key, spec)
    if why is not None:
        warning('evaluate', f'{path}: a damaged record, {why}; its run is made again')
        return None
    return record if usable(record, key) else None


#: The counts and totals of a record's metrics, each a finite number >= 0 (T_t and the
#: other means may be null: no trip of the window finished): in every record of the
#: current metrics (:data:`METRICS_VERSION`), and where an older record holds them.
COUNTED_METRICS = ('tts_veh_h', 'delay_veh_h', 'vehicles', 'completed', 'unfinished')


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def damage(record, key: str, spec: RunSpec | None = None) -> str | None:
    """What is wrong with a stored record of run ``key`` (None: nothing). Only successful
    records are stored, so a record that is not one, of another key or run than its file
    name's, or whose metrics are not numbers (the counts and totals >= 0 and finite) is
    damaged."""
    if not isinstance(record, dict):
        return f'a JSON {type(record).__name__}, not a record'
    if record.get('status') != 'ok':
        return f"status {record.get('status')!r}, not 'ok'"
    if record.get('key') != key:
        return f"its key field is {record.get('key')!r}"
    metrics = record.get('metrics')
    if not isinstance(metrics, dict):
        return "it has no 'metrics' object"
    current = record.get('metrics_version', 1) >= METRICS_VERSION
    for name in COUNTED_METRICS:
        v = metrics.get(name)
        if (current or name in metrics) and not (_number(v) and math.isfinite(v) and v >= 0):
            return f'metrics.{name} is {v!r}, not a finite number >= 0'
    for name, v in metrics.items():
        if not (v is None or _number(v) or isinstance(v, dict)):
            return f'metrics.{name} is {v!r}, not a number'
    if spec is not None:
        for field in ('scenario', 'controller', 'seed'):
            if record.get(field) != getattr(spec, field):
                return (f'its {field} is {record.get(field)!r}, where its key is the run of '
                        f'{field} {getattr(spec, field)!r}')
    return None


def usable(record: dict, key: str) -> bool:
    """Whether a stored record answers run ``key``: successful, of that key, and its metrics
    of the current definition (:data:`METRICS_VERSION`; a complete cohort's are the same
    under every version)."""
    if record.get('status') != 'ok' or record.get('key') != key:
        return False
    return (record.get('metrics_version', 1) >= METRICS_VERSION
            or record.get('metrics', {}).get('unfinished', 1) == 0)


def records_read(folders: Sequence[Path], key: str, spec: RunSpec | None = None
                 ) -> dict | None:
    """The record of ``key`` in read-only record folders (each folder and its subfolders,
    one level down, e.g. ``docs/results`` and its ``<scenario>/`` folders), or None."""
    for folder in folders:
        for path in (Path(folder) / f'{key}.json', *Path(folder).glob(f'*/{key}.json')):
            hit = cache_read(path.parent, key, spec)
            if hit is not None:
                return hit
    return None


def cache_write(cache_dir: Path, record: dict) -> None:
    """Write a successful record atomically (temp file, fsync, rename)."""
    cache_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(cache_dir / f'{record["key"]}.json', json.dumps(record), fsync=True)


# -- The grid ----------------------------------------------------------------------------------

def grid(scenarios: Iterable[str], controllers: Iterable[str], seeds: Iterable[int], *,
         duration_s: float | None = None, warmup_s: float | None = None
         ) -> list[RunSpec]:
    """All runs, seed-major, then scenario, then controller: an interrupted evaluation has
    every scenario and controller of its first seeds (common random numbers), so its cache
    already answers ``--seeds`` of those.  A scenario, controller or seed given twice is run
    once."""
    seeds = list(dict.fromkeys(int(seed) for seed in seeds))
    scenarios, controllers = list(dict.fromkeys(scenarios)), list(dict.fromkeys(controllers))
    return [RunSpec(s, c, seed, duration_s, warmup_s)
            for seed in seeds for s in scenarios for c in controllers]


@dataclass
class EvaluationResult:
    """Records of every run (cached or new, in grid order) and what happened."""

    records: list[dict]
    ran: int
    cached: int
    failed: list[dict]
    wall_s: float


def evaluate(specs: Sequence[RunSpec], *, workers: int = 1, cache_dir: Path | None = None,
             use_cache: bool = True, progress: bool = False,
             registry: Mapping[str, Callable] | None = None,
             on_record: Callable[[dict], None] | None = None,
             scenarios_file: Path | None = None,
             backend: Backend | None = None,
             agent_config: Path | None = None,
             feedback_config: Path | None = None,
             records: Sequence[Path] = ()) -> EvaluationResult:
    """Run ``specs`` (cache first), ``workers`` processes; never raises for a failed run.

    Args:
        specs: The runs (:func:`grid`).
        workers: Worker processes (>= 1), one SUMO each; on Ray, the tasks in flight.
        cache_dir: Result cache; default :func:`default_cache_dir`.
        use_cache: False reruns everything (the results are still written to the cache).
        progress: A tqdm bar over the runs.
        registry: Controller factories by name (default ``ftc_ros.registry.CONTROLLERS``); must
            be importable by the workers (module-level callables).
        on_record: Called in the parent with each new record as it arrives.
        scenarios_file: A ``scenarios.yaml`` to use instead of the shipped one (settings,
            driver model, scenarios); it is part of every run's key.
        backend: Where the runs go (:class:`ftc_ros.backends.Backend`); None: local
            processes.
        agent_config: An ``agent.yaml`` instead of the shipped one, for both agents (a
            variant: another fallback, another upstream sign) and the constants the
            feedback laws read from it (another corridor's C_b); part of their runs' keys.
        feedback_config: A ``feedback.yaml`` instead of the shipped one, for the feedback
            law, ALINEA and the law the agents fall back on; part of their runs' keys.
            With ``registry`` left None, the controllers are built from these two
            (:func:`ftc_ros.registry.with_configs`).
        records: Read-only folders of records, read after ``cache_dir``
            (:func:`records_read`); a run found there is not run again, and nothing is
            written to them.

    Raises:
        EvaluationError: Bad input, before any run (see :func:`check_inputs`).
        ftc_ros.backends.BackendError: Ray is missing or its cluster is not reached,
            before any run.
    """
    if workers < 1:
        raise EvaluationError(f'--workers must be >= 1, got {workers}')
    for folder in records:
        if not Path(folder).is_dir():
            raise EvaluationError(f'--records {folder}: not a folder')
    try:
        if registry is None:
            registry = with_configs(agent_config, feedback_config)
        book = load_scenarios(scenarios_file)
    except ConfigError as exc:
        raise EvaluationError(str(exc)) from exc
    check_inputs(sorted({s.scenario for s in specs}), sorted({s.controller for s in specs}),
                 book, registry)
    for times in {(s.duration_s, s.warmup_s) for s in specs}:
        check_times(*times, {s.scenario: book.get(s.scenario) for s in specs
                             if (s.duration_s, s.warmup_s) == times})
    cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    common = common_digests(scenarios_file, book)
    sources = {name: source_files(book, name) for name in {s.scenario for s in specs}}
    inputs = {c: controller_inputs(c, agent_config, feedback_config)
              for c in {s.controller for s in specs}}
    keys = [run_key(s, book, inputs[s.controller], common) for s in specs]
    started = time.monotonic()
    done: dict[int, dict] = {}
    if use_cache:
        for i, key in enumerate(keys):
            hit = cache_read(cache_dir, key, specs[i])
            if hit is None:
                hit = records_read(records, key, specs[i])
            if hit is not None:
                done[i] = hit
    cached = len(done)
    todo = [i for i in range(len(specs)) if i not in done]
    bar = None
    if progress:
        import sys

        from tqdm import tqdm
        bar = tqdm(total=len(specs), initial=cached, unit='run', desc='evaluate',
                   file=sys.stderr)
    backend = LOCAL if backend is None else backend

    def lost(i: int, error: str) -> dict:
        return dict(key=keys[i], scenario=specs[i].scenario, controller=specs[i].controller,
                    seed=specs[i].seed, status='failed', wall_s=None, error=error)

    def arrived(i: int, record: dict) -> None:
        if record.get('status') == 'ok':   # its controller's files, then the shared ones
            record = unchanged_files(record, inputs[specs[i].controller],
                                     controller_inputs(record['controller'], agent_config,
                                                       feedback_config))
        if record.get('status') == 'ok':
            record = unchanged_files(record, common, common_digests(scenarios_file, book))
        if record.get('status') == 'ok':     # a scenario's own demand file or field data
            record = unchanged_files(record, sources[specs[i].scenario],
                                     source_files(book, specs[i].scenario))
        done[i] = record
        if record.get('status') == 'ok':
            cache_write(cache_dir, record)
        if on_record is not None:
            on_record(record)
        if bar is not None:
            bar.update(1)
            if record.get('status') != 'ok':
                bar.write(f'run failed: {record["scenario"]} / '
                          f'{record["controller"]} / seed {record["seed"]}: '
                          f'{record.get("error")}')

    try:
        if backend.is_ray and todo:
            with ray_tasks(backend, workers, fresh_process=True) as tasks:
                packed = [(specs[i], keys[i], registry, scenarios_file) for i in todo]
                for n, outcome in tasks.as_completed(_execute_packed, packed):
                    i = todo[n]
                    arrived(i, lost(i, str(outcome)) if isinstance(outcome, WorkerLost)
                            else outcome)
        else:
            _run_local(todo, specs, keys, registry, scenarios_file, workers, lost, arrived)
    finally:
        if bar is not None:
            bar.close()
    records = [done[i] for i in range(len(specs))]
    failed = [r for r in records if r.get('status') != 'ok']
    return EvaluationResult(records, len(specs) - cached, cached, failed,
                            time.monotonic() - started)


def unchanged_files(record: dict, then: Mapping[str, str], now: Mapping[str, str]) -> dict:
    """``record``, or a failed copy of it when the files its key was made from (``then``,
    file name -> sha256) are no longer those (``now``): the run may have read either, so
    it is cached under neither (a table trained over the shipped one meanwhile, or a
    calibration that rewrites ``cycle_model.yaml``)."""
    if now == then:
        return record
    changed = sorted(k for k in then.keys() | now.keys() if then.get(k) != now.get(k))
    return dict(record, status='failed',
                error=f'{", ".join(changed)} changed during the evaluation: the run is not '
                      'cached; run the evaluation again')


def _run_local(todo: list[int], specs, keys, registry, scenarios_file, workers: int,
               lost: Callable[[int, str], dict], arrived: Callable[[int, dict], None]) -> None:
    """Run ``specs[i]`` for ``i`` in ``todo`` in spawned worker processes, a fresh one per
    run; hand each record to ``arrived``.  The runs of a broken pool (a worker died) are
    retried once in a fresh pool, then reported through ``lost``."""
    attempts: dict[int, int] = {i: 0 for i in todo}
    while todo:
        retry: list[int] = []
        with spawn_pool(min(workers, len(todo)), max_tasks_per_child=1) as pool:
            futures = {pool.submit(_execute_packed,
                                   (specs[i], keys[i], registry, scenarios_file)): i
                       for i in todo}
            for fut in cf.as_completed(futures):
                i = futures[fut]
                try:
                    record = fut.result()
                except cf.process.BrokenProcessPool:
                    attempts[i] += 1
                    if attempts[i] < 2:
                        retry.append(i)
                        continue
                    record = lost(i, 'the worker process died (a SUMO crash or a killed process)')
                arrived(i, record)
        todo = sorted(retry)
