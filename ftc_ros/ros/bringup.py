"""Bring up the system for one scenario: simulator, signal planner, agent, optional recorder.

They run as separate processes talking over DDS, and are shut down together.

    bringup --scenario moderate --seed 1 [--record runs/moderate_s1] [--learning]

The stand-in for ``ros2 launch ftc_ros ftc_bringup.launch.py`` where there is no ``launch``
(this machine); on a ROS install the launch file starts the same nodes.  Each node is
started as ``python -m <module> --ros-args --params-file config/<node>.yaml -p ...``.  The
simulator runs the scenario in lockstep and exits when it is over; then the other nodes get
SIGINT (the agent saves its table, the recorder closes its bag) and the run's metrics are
printed.  Ctrl-C, SIGTERM or SIGHUP stop everything the same way, and the nodes get SIGINT
if bring-up itself is killed (Linux).  Without ``ROS_DOMAIN_ID`` in the
environment each run takes a ROS domain of its own, so runs at once never hear each other
(docs/INTERFACES.md).
"""
from __future__ import annotations

import argparse
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
import json
import math
import os
from pathlib import Path
import signal
import shutil
import subprocess
import sys
import tempfile
import threading
import time

from ftc_contracts.config import ConfigError, config_path
from ftc_contracts.console import error, warning
from ftc_contracts.control import check_controllable
from ftc_contracts.files import check_output_file, hold_file
from ftc_contracts.processes import die_with_parent
from ftc_contracts.ros import codec
from ftc_contracts.ros import interfaces as itf
from ftc_contracts.ros.domains import DomainClaim, claim_domain, first_free
from ftc_ros.agent.qtable_io import QTABLE_FILE, QTableError, load_qtable
from ftc_ros.registry import CONTROLLERS, add_config_arguments, shipped_constants, with_configs
from sim_ros.network import load_network_spec
from sim_ros.scenario import load_scenarios
from sim_ros.sumo_seam import seed_problem

#: executable -> (module, params file of config/: the module's file name, .yaml)
NODES = {name: (n.module.removesuffix('.py').replace('/', '.'),
                Path(n.module).with_suffix('.yaml').name) for name, n in itf.NODES.items()}


#: The ROS domain ids bring-up gives its runs when the environment sets none: each run the
#: first one no other run on this machine holds. All lie below 102, whose DDS ports stay
#: below Linux's ephemeral port range (docs.ros.org, "The ROS_DOMAIN_ID"); 0-9 are left
#: to the user's own ROS graph, and the tests claim theirs in 10-45 (test/conftest.py).
DOMAIN_IDS = range(50, 102)


@contextmanager
def run_domain() -> Iterator[DomainClaim]:
    """The ROS domain of a run, claimed by this run until the end
    (:mod:`ftc_contracts.ros.domains`: the claim reaches as far as localhost discovery):
    ``ROS_DOMAIN_ID`` when the environment sets it, else the first id of
    :data:`DOMAIN_IDS` that no other bring-up holds.

    Raises:
        ConfigError: ``ROS_DOMAIN_ID`` is not an id, or another bring-up on this machine
            holds it: the two runs would hear each other's topics.
        RuntimeError: Every id of :data:`DOMAIN_IDS` is held.
    """
    given = os.environ.get('ROS_DOMAIN_ID')
    if given:
        try:
            domain = int(given)
        except ValueError:
            raise ConfigError(f'ROS_DOMAIN_ID={given!r} is not a ROS domain id') from None
        claim = claim_domain(domain)
        if claim is None:
            raise ConfigError(f'ROS_DOMAIN_ID={domain} is held by another bring-up on this '
                              'machine (the two runs would hear each other); unset it, and '
                              'bring-up takes a free domain, or give another')
    else:
        claim = first_free(DOMAIN_IDS)
        if claim is None:
            raise RuntimeError(f'every ROS domain id {DOMAIN_IDS.start}-'
                               f'{DOMAIN_IDS.stop - 1} is held by another bring-up; set '
                               'ROS_DOMAIN_ID')
    with claim:
        yield claim


def error_line(log: Path) -> str:
    """The node's own error line from its log ('' when there is none)."""
    try:
        lines = log.read_text(errors='replace').splitlines()
    except OSError:
        return ''
    for line in reversed(lines):
        if line.startswith('error:') or 'Error' in line.split(':', 1)[0]:
            return line.strip()
    return lines[-1].strip() if lines else ''


@dataclass
class Process:
    name: str
    popen: subprocess.Popen




class Stopped(KeyboardInterrupt):
    """SIGTERM or SIGHUP received while bring-up ran (:func:`stopped_by_sigterm`)."""

    def __init__(self, signum: int):
        super().__init__(f'stopped by {signal.Signals(signum).name}')
        self.signum = signum


def _default_sigint() -> None:
    """In a node's process before it starts: SIGINT back to its default, and unblocked. A
    parent that ignores SIGINT (a background job of a script) or blocks it (a Ray worker)
    passes that on across exec, and the node could not be stopped cleanly (the recorder
    would leave its bag without metadata).  And SIGINT when bring-up dies, however it dies
    (SIGKILL included; Linux), so that no node is left running to join a later run."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    die_with_parent(signal.SIGINT)


@contextmanager
def stopped_by_sigterm() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`Stopped` (a KeyboardInterrupt) meanwhile, as Ctrl-C
    does, so that the nodes are stopped the same way (what ``timeout``, a CI runner,
    systemd or Ray send).  Only in the main thread, where Python handles signals."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise Stopped(signum)
    before = {s: signal.signal(s, interrupt) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)


def _recording(log: Path) -> bool:
    """Whether the recorder had started recording (its log says so): one that exits before
    has failed to start (a bad bag path, say), and fails the bring-up."""
    try:
        return 'recording ' in log.read_text(errors='replace')
    except OSError:
        return False


def node_command(name: str, overrides: Sequence[tuple]) -> list[str]:
    """The command line that starts node ``name`` with parameter ``overrides``."""
    module, params = NODES[name]
    cmd = [sys.executable, '-m', module, '--ros-args', '--params-file',
           str(config_path(params))]
    for key, value in overrides:
        if isinstance(value, bool):
            value = 'true' if value else 'false'
        cmd += ['-p', f'{key}:={value}']
    return cmd


def uses_planner(scenario: str, scenarios_file: Path | None) -> bool:
    """Whether the scenario's signals come from the planner (else fixed plans)."""
    book, spec = _scenario_network(scenario, scenarios_file)
    return book.settings.signal_control == 'planner' and spec.n_intersections > 0


def _scenario_network(scenario: str, scenarios_file: Path | None):
    """(the scenario book, the network description of ``scenario``)."""
    book = load_scenarios(scenarios_file)
    return book, load_network_spec(book.get(scenario).network, book.networks_file)


def stop(processes: Sequence[Process], grace_s: float = 15.0) -> None:
    """SIGINT every process still running, then wait; kill what is left after the grace."""
    for p in processes:
        if p.popen.poll() is None:
            p.popen.send_signal(signal.SIGINT)
    end = time.monotonic() + grace_s
    for p in processes:
        try:
            p.popen.wait(timeout=max(0.1, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.popen.kill()
            p.popen.wait()


@dataclass(frozen=True)
class BringupOptions:
    """How :func:`bring_up` runs the nodes.

    Attributes:
        record: Record every topic into this bag folder; None records nothing.
        storage: Bag storage plugin, 'mcap' or 'sqlite3'.
        controller: The agent node's controller (``ftc_ros.registry`` names).
        learning: The agent learns online.
        explore: The agent explores without learning.
        exploration_seed: Seed of the agent's exploration generator.
        table: Q-table for the agent; None: the shipped one.
        save_path: Where a learning agent saves its table.
        agent_config: An ``agent.yaml`` for the agent node other than the shipped one.
        feedback_config: A ``feedback.yaml`` for the agent node other than the shipped one.
        scenarios_file: A ``scenarios.yaml`` other than the shipped one.
        timeout_s: Wall-clock limit of the run, s.
        log_dir: Folder of the nodes' logs; None: a temporary folder.
        respawn: Nodes restarted when they exit during the run (launch's
            ``respawn=True``); meanwhile the simulator steps fail-safe. A learning agent
            restarts from its last saved table.
        max_respawns: Restarts allowed per node; one more exit fails the run.
    """

    record: Path | None = None
    storage: str = 'mcap'
    controller: str = 'ql_coordinated'
    learning: bool = False
    explore: bool = False
    exploration_seed: int = 0
    table: Path | None = None
    save_path: Path | None = None
    agent_config: Path | None = None
    feedback_config: Path | None = None
    scenarios_file: Path | None = None
    timeout_s: float = 3600.0
    log_dir: Path | None = None
    respawn: tuple[str, ...] = ('agent', 'signal_planner')
    max_respawns: int = 3


def bring_up(scenario: str, seed: int, options: BringupOptions = BringupOptions()) -> dict:
    """Run one scenario through the ROS nodes; the simulator's metrics (and return codes).

    Raises:
        RuntimeError: A node failed, or the run took longer than ``options.timeout_s``
            (wall s); the nodes' logs are named.
    """
    with stopped_by_sigterm(), run_domain() as claim:
        return _bring_up(scenario, seed, options, claim)


def _bring_up(scenario: str, seed: int, o: BringupOptions, claim: DomainClaim) -> dict:
    record, scenarios_file = o.record, o.scenarios_file
    planner = uses_planner(scenario, scenarios_file)  # an unknown scenario: before any folder
    if o.controller not in CONTROLLERS:   # and what the agent node would refuse at start
        raise ConfigError(f'--controller: unknown controller {o.controller!r}; known: '
                          f'{", ".join(CONTROLLERS)}')
    if seed_problem(seed):
        raise ConfigError(f'--seed {seed_problem(seed)}')
    if o.controller != 'none':   # what the runner refuses in-process: fail-safe here
        book, spec = _scenario_network(scenario, scenarios_file)
        if spec.freeway is not None:
            try:
                check_controllable(book.settings.control_period_s, book.settings.meter_green_s,
                                   spec.freeway.speed_limit_kmh)
            except ValueError as exc:
                raise ConfigError(f'--controller {o.controller}: {exc}') from None
    if not (math.isfinite(o.timeout_s) and o.timeout_s > 0):
        raise ConfigError(f'--timeout must be a number of seconds > 0, got {o.timeout_s}')
    if record is not None and Path(record).exists():
        raise ConfigError(f'--record {record}: exists; a bag is never overwritten')
    if o.table is not None:   # what the agent node would refuse once started
        try:
            load_qtable(o.table)
        except (QTableError, FileNotFoundError) as exc:
            raise ConfigError(f'--table {exc}') from None
    with_configs(o.agent_config, o.feedback_config)   # a malformed one: before any node
    if o.save_path is not None:   # what the agent node would refuse once started, or ignore
        if not o.learning:        # (last: its check makes the save path's folder)
            raise ConfigError('--save-path is where a learning agent saves its table: give '
                              '--learning too (without it nothing is saved)')
        check_output_file(Path(o.save_path), f'--save-path {o.save_path}', QTABLE_FILE)
    own_logs = o.log_dir is None
    log_dir = Path(o.log_dir or tempfile.mkdtemp(prefix='ftc-bringup-'))
    result_file = log_dir / 'result.json'
    # two bring-ups on one --log-dir would write one result.json and mix their logs
    with hold_file(result_file, '--log-dir', 'another bring-up'):
        result_file.unlink(missing_ok=True)    # an earlier run's: never read as this one's
        return _run_nodes(scenario, seed, o, claim, planner, log_dir, own_logs)


def _run_nodes(scenario: str, seed: int, o: BringupOptions, claim: DomainClaim,
               planner: bool, log_dir: Path, own_logs: bool) -> dict:
    record, scenarios_file = o.record, o.scenarios_file
    result_file = log_dir / 'result.json'
    common = [('scenario', scenario), ('seed', seed)]
    if scenarios_file:
        # absolute: a node's own folder need not be this one
        common.append(('scenarios_file', str(Path(scenarios_file).resolve())))
    agent = [('controller', o.controller), ('learning', o.learning), ('explore', o.explore),
             ('exploration_seed', o.exploration_seed)]
    if o.table:
        agent.append(('table_path', str(o.table)))
    if o.save_path:
        agent.append(('save_path', str(o.save_path)))
    for name, value in (('agent_config', o.agent_config), ('feedback_config', o.feedback_config)):
        if value:
            agent.append((name, str(Path(value).resolve())))
    # each node holds its answers until every listener of its topics has matched (a
    # subscriber that matches late loses what was published before)
    running = ['sim', 'agent'] + (['signal_planner'] if planner else []) + \
        (['recorder'] if record else [])
    agent.append(('wait_for_subscribers', itf.listeners('agent', running)))
    plan = ([('signal_planner', common + [('wait_for_subscribers',
                                           itf.listeners('signal_planner', running))])]
            if planner else [])
    order = ([('recorder', [('bag_path', str(record)), ('storage', o.storage)])]
             if record else []) + plan + [('agent', agent)]
    sim = common + [('result_file', str(result_file)),
                    ('wait_for_subscribers', itf.listeners('sim', running))]
    processes: list[Process] = []
    respawns: dict[str, int] = {}
    recorder_lost: dict[str, int] = {}   # the recorder's exit status, if it died in the run
    env = dict(os.environ, ROS_DOMAIN_ID=str(claim.domain))
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    overrides_of = dict(order + [('sim', sim)])

    def start(name: str, mode: str = 'w') -> subprocess.Popen:
        log = open(log_dir / f'{name}.log', mode)
        return subprocess.Popen(node_command(name, overrides_of[name]), stdout=log,
                                stderr=subprocess.STDOUT, env=env,
                                preexec_fn=_default_sigint,
                                # the domain stays claimed until the last node has exited,
                                # even if bring-up itself is killed first
                                pass_fds=(claim.fileno(),))

    try:
        for name, _ in order + [('sim', sim)]:
            processes.append(Process(name, start(name)))
        sim_p = processes[-1].popen
        end = time.monotonic() + o.timeout_s
        while sim_p.poll() is None:
            for p in processes[:-1]:
                if p.popen.poll() is None or p.name in recorder_lost:
                    continue
                log = log_dir / f'{p.name}.log'
                if p.name == 'recorder' and _recording(log):   # the run needs it no more
                    recorder_lost[p.name] = p.popen.returncode   # once it started: the run
                    with open(log, 'a') as f:                    # goes on, its bag kept
                        f.write(f'\n[bringup] recorder exited with {p.popen.returncode}; '
                                'the run goes on unrecorded\n')
                    continue
                if p.name in o.respawn and respawns.get(p.name, 0) < o.max_respawns:
                    respawns[p.name] = respawns.get(p.name, 0) + 1
                    if p.name == 'agent' and o.learning and o.save_path \
                            and Path(o.save_path).is_file():   # from its last table
                        overrides_of['agent'] = [kv for kv in overrides_of['agent']
                                                 if kv[0] != 'table_path'] + [
                            ('table_path', str(o.save_path))]
                    with open(log, 'a') as f:
                        f.write(f'\n[bringup] {p.name} exited with {p.popen.returncode}; '
                                f'respawn {respawns[p.name]} of {o.max_respawns}\n')
                    p.popen = start(p.name, 'a')
                    continue
                raise RuntimeError(f'node {p.name} exited with {p.popen.returncode}: '
                                   f'{error_line(log)} (log: {log})')
            if time.monotonic() > end:
                raise RuntimeError(f'the run took longer than {o.timeout_s:g} s; logs in '
                                   f'{log_dir}')
            time.sleep(0.2)
        if sim_p.returncode != 0 or not result_file.exists():
            raise RuntimeError(f'the simulator exited with {sim_p.returncode}: '
                               f'{error_line(log_dir / "sim.log")} (log: '
                               f'{log_dir / "sim.log"})')
    finally:
        # the recorder last, so that it has everything the others sent
        stop([p for p in processes if p.name != 'recorder'])
        stop([p for p in processes if p.name == 'recorder'])
    # a metric with no value (no trip counted) is null in the file: NaN here, as in-process
    out = {k: math.nan if v is None else v
           for k, v in json.loads(result_file.read_text()).items()}
    out['return_codes'] = {p.name: p.popen.returncode for p in processes}
    out['respawns'] = respawns
    out['recorder_exited'] = recorder_lost.get('recorder')
    if recorder_lost:
        out['recorder_error'] = error_line(log_dir / 'recorder.log')
    out['ros_domain_id'] = claim.domain
    if own_logs and not recorder_lost:   # a temporary folder of ours, the run went well
        shutil.rmtree(log_dir, ignore_errors=True)
    else:
        out['log_dir'] = str(log_dir)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='bringup', description=__doc__.splitlines()[0])
    p.add_argument('--scenario', default='high_incident',
                   help='a scenario of config/scenarios.yaml (default high_incident, a '
                        'corridor run of minutes; smoke takes seconds)')
    p.add_argument('--seed', type=int, default=1, help='default 1')
    p.add_argument('--record', type=Path, help='record every interface topic to this bag')
    p.add_argument('--storage', default='mcap', choices=('mcap', 'sqlite3'))
    p.add_argument('--controller', default='ql_coordinated',
                   help='the agent node hosts it: none, feedback, alinea, ql_uncoordinated '
                        'or ql_coordinated (default)')
    p.add_argument('--learning', action='store_true', help='the agent learns online')
    p.add_argument('--table', type=Path, help='Q-table for the agent (default: shipped)')
    p.add_argument('--save-path', type=Path, help="the learning agent's table")
    add_config_arguments(p, ' (the agent node\'s)')
    p.add_argument('--scenarios-file', type=Path,
                   help='a scenarios.yaml of your own (with its networks_file: a corridor of '
                        'your own; docs/CORRIDOR.md)')
    p.add_argument('--timeout', type=float, default=3600.0, help='wall s (default 3600)')
    p.add_argument('--log-dir', type=Path, help="folder for the nodes' logs")
    p.add_argument('--no-respawn', action='store_true',
                   help='fail the run when the agent or the planner exits (default: '
                        'restart them, up to 3 times each, the simulator fail-safe meanwhile)')
    args = p.parse_args(argv)
    try:
        said = shipped_constants(load_scenarios(args.scenarios_file).networks_file,
                                 [args.controller], args.agent_config, args.feedback_config)
        if said:
            warning('bringup', said)
        out = bring_up(args.scenario, args.seed, BringupOptions(
            record=args.record, storage=args.storage, controller=args.controller,
            learning=args.learning, table=args.table, save_path=args.save_path,
            agent_config=args.agent_config, feedback_config=args.feedback_config,
            scenarios_file=args.scenarios_file, timeout_s=args.timeout, log_dir=args.log_dir,
            respawn=() if args.no_respawn else BringupOptions.respawn))
    except (ConfigError, RuntimeError) as exc:
        error('bringup', str(exc))
        return 2
    except KeyboardInterrupt as exc:   # the nodes are stopped by now
        return 128 + getattr(exc, 'signum', signal.SIGINT)
    print(f"{out['scenario']} seed {out['seed']} through ROS ({args.controller}): "
          + codec.metrics_line(out)
          + ''.join(f'; {name} respawned {n}x' for name, n in out['respawns'].items()))
    if args.record:
        print(f'bag: {args.record}')
    if out['recorder_exited'] is not None:
        remedy = (f'`recover_bag {args.record}` writes what it holds to a new bag'
                  if args.storage == 'mcap' else 'recover_bag reads MCAP bags only')
        error('bringup', f"the recorder exited with {out['recorder_exited']} during the run "
                         f"({out['recorder_error']}), which went on unrecorded: {args.record} "
                         f'is not closed; {remedy}')
        return 1
    return 0


if __name__ == '__main__':
    os.environ.setdefault('PYTHONUNBUFFERED', '1')
    sys.exit(main())
