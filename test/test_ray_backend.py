"""Tests of the backend choice (ftc_ros.backends): the options and their errors (pure), and
small real SUMO runs on a local Ray instance of 2 CPUs: the same records and tables as the
local processes, a killed task's process retried, a killed driver resumed from the cache."""
import dataclasses
import json
import os
from pathlib import Path
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from ftc_contracts.control import NoControl
from helpers import Crashy
from ftc_eval.cli import main as evaluate_main
from ftc_eval.harness import evaluate, grid
from ftc_ros import backends
from ftc_ros.agent.config import load_agent_config
from ftc_ros.agent.qtable_io import load_qtable
from ftc_ros.backends import Backend, BackendError
from ftc_ros.training.cli import main as train_main

HERE = Path(__file__).resolve().parent
RAY = Backend('ray')
#: Short smoke runs (single section): 300 s simulated, 60 s warm-up.
SHORT = dict(duration_s=300.0, warmup_s=60.0)


def without_wall_time(records):
    return [{k: v for k, v in r.items() if k != 'wall_s'} for r in records]


# -- The choice and its errors (no Ray, no SUMO) -----------------------------------------------

def test_backend_names_and_address_need_ray():
    assert Backend() == backends.LOCAL and not Backend().is_ray
    assert Backend('ray', 'head:6379').describe() == 'Ray at head:6379'
    with pytest.raises(BackendError, match='unknown backend'):
        Backend('spark')
    with pytest.raises(BackendError, match='needs --backend ray'):
        Backend('local', 'head:6379')


def test_commands_refuse_an_address_without_ray(tmp_path, capsys):
    assert evaluate_main(['--seeds', '1', '--address', 'head:6379',
                          '--out', str(tmp_path / 'o')]) == 2
    assert 'needs --backend ray' in capsys.readouterr().err
    assert train_main(['--episodes', '1', '--address', 'head:6379']) == 2
    assert 'needs --backend ray' in capsys.readouterr().err
    assert not (tmp_path / 'o').exists()


def test_ray_backend_without_ray_says_how_to_install_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, 'ray', None)           # as if Ray were not installed
    for command in (evaluate_main, train_main):
        assert command(['--backend', 'ray', '--out', str(tmp_path / 'o')]) == 2
        assert 'pip install -r requirements-ray.txt' in capsys.readouterr().err
    with pytest.raises(BackendError, match='requirements-ray.txt'):
        with backends.ray_tasks(RAY, 1):
            pass


@dataclasses.dataclass(frozen=True)
class _Task:
    n: int
    table: object = None


def _scaled(task):
    return task.n * task.table['k'], id(task.table) != 0


def test_split_shared_needs_one_object_in_every_item():
    table = {'k': 3}
    value, stripped = backends.split_shared([_Task(1, table), _Task(2, table)], 'table')
    assert value is table and stripped == [_Task(1), _Task(2)]
    with pytest.raises(ValueError, match="same 'table'"):
        backends.split_shared([_Task(1, table), _Task(2, {'k': 3})], 'table')
    with pytest.raises(ValueError, match='no items'):
        backends.split_shared([], 'table')


@pytest.mark.slow
def test_a_shared_field_is_put_once_and_given_back_to_every_task(
        ray_workers_import_the_tests):
    table = {'k': 3}
    tasks = [_Task(n, table) for n in range(5)]
    with backends.ray_tasks(RAY, 2) as remote:
        shared = remote.map(_scaled, tasks, shared='table')
        inline = remote.map(_scaled, tasks)
    assert shared == inline == [(3 * n, True) for n in range(5)]


def test_an_unreachable_cluster_is_one_line_and_exit_2(tmp_path, capsys):
    pytest.importorskip('ray')
    port = closed_port()
    started = time.monotonic()
    assert evaluate_main(['--scenario', 'smoke', '--controller', 'none', '--seeds', '1',
                          '--backend', 'ray', '--address', f'127.0.0.1:{port}',
                          '--out', str(tmp_path / 'o'), '--cache-dir', str(tmp_path / 'c'),
                          '--no-progress']) == 2
    assert time.monotonic() - started < backends.CONNECT_TIMEOUT_S + 20
    err = capsys.readouterr().err.strip()
    assert err.startswith(f'evaluate: error: --address 127.0.0.1:{port}: no Ray cluster reached')
    assert len(err.splitlines()) == 1


def test_a_port_that_is_not_a_ray_heads_is_one_line_and_exit_2(tmp_path, capsys):
    # it accepts TCP, so the probe passed, and ray.init retried for minutes (a dashboard's
    # port, say); Ray's own timeouts end the process, so the trial runs in a child
    pytest.importorskip('ray')
    import socket
    import threading
    server = socket.socket()
    server.bind(('127.0.0.1', 0))
    server.listen(8)
    port = server.getsockname()[1]
    stop = threading.Event()

    def accept():
        server.settimeout(0.5)
        held = []
        while not stop.is_set():
            try:
                held.append(server.accept()[0])     # and never answer
            except OSError:
                continue
        for c in held:
            c.close()
    threading.Thread(target=accept, daemon=True).start()
    started = time.monotonic()
    try:
        code = evaluate_main(['--scenario', 'smoke', '--controller', 'none', '--seeds', '1',
                              '--backend', 'ray', '--address', f'127.0.0.1:{port}',
                              '--out', str(tmp_path / 'o'), '--cache-dir', str(tmp_path / 'c'),
                              '--no-progress'])
    finally:
        stop.set()
    assert code == 2 and time.monotonic() - started < backends.RAY_PROBE_TIMEOUT_S + 20
    err = capsys.readouterr().err.strip()
    assert err.startswith(f'evaluate: error: --address 127.0.0.1:{port}: not a Ray cluster that '
                          'answers (') or 'no Ray cluster answered within' in err, err
    assert len(err.splitlines()) == 1 and not (tmp_path / 'c').exists()


def closed_port() -> int:
    """A local TCP port nothing listens on (bound, then released)."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


# -- Real runs on a local Ray instance ---------------------------------------------------------

class _KilledOnce(NoControl):
    """Kills its worker process on the first attempt of a run (the marker file is absent),
    as a node lost mid-run would; the retry runs as ``none`` does."""

    name = 'killed_once'

    def reset(self, layout):
        marker = Path(os.environ['FTC_TEST_KILL_MARKER'])
        if not marker.exists():
            marker.write_text(str(os.getpid()))
            os.kill(os.getpid(), signal.SIGKILL)
        super().reset(layout)


REGISTRY = {'none': NoControl, 'killed_once': _KilledOnce, 'crashy': Crashy}


@pytest.fixture
def ray_workers_import_the_tests(monkeypatch):
    """Ray's local workers inherit the environment: put test/ on their path."""
    pytest.importorskip('ray')
    path = os.environ.get('PYTHONPATH')
    monkeypatch.setenv('PYTHONPATH', str(HERE) + (os.pathsep + path if path else ''))


@pytest.mark.requires_sumo
@pytest.mark.slow
def test_evaluation_records_are_the_same_on_ray_and_local_processes(tmp_path,
                                                                    single_section_net):
    pytest.importorskip('ray')
    specs = grid(['smoke'], ['none', 'ql_coordinated'], [1, 2], **SHORT)
    local = evaluate(specs, workers=2, cache_dir=tmp_path / 'local', use_cache=False)
    arrived = []
    on_ray = evaluate(specs, workers=2, cache_dir=tmp_path / 'ray', use_cache=False,
                      progress=True, backend=RAY, on_record=arrived.append)
    assert not local.failed and not on_ray.failed and len(arrived) == 4
    assert without_wall_time(on_ray.records) == without_wall_time(local.records)
    assert sorted(p.name for p in (tmp_path / 'ray').glob('*.json')) == \
        sorted(p.name for p in (tmp_path / 'local').glob('*.json'))


@pytest.mark.requires_sumo
@pytest.mark.slow
def test_a_killed_task_process_is_retried_and_failed_runs_are_reported_by_name(
        tmp_path, monkeypatch, capsys, single_section_net, ray_workers_import_the_tests):
    marker = tmp_path / 'killed'
    monkeypatch.setenv('FTC_TEST_KILL_MARKER', str(marker))
    specs = grid(['smoke'], ['none', 'killed_once'], [1], **SHORT) + \
        grid(['smoke'], ['crashy'], [2, 3], **SHORT)
    result = evaluate(specs, workers=2, cache_dir=tmp_path / 'cache', registry=REGISTRY,
                      backend=RAY, progress=True)
    assert marker.exists()                    # the first attempt's process was killed
    none, retried, boom, died = result.records
    assert retried['controller'] == 'killed_once' and retried['status'] == 'ok'
    assert none['status'] == 'ok' and retried['metrics'] == none['metrics']  # the same run
    assert (boom['status'], died['status']) == ('failed', 'failed')
    assert 'boom in seed 2' in boom['error']
    assert 'worker process died' in died['error'] and 'on 3 attempts' in died['error']
    printed = capsys.readouterr()                     # the bar's per-run lines
    lines = printed.out + printed.err
    assert 'run failed: smoke / crashy / seed 2: RuntimeError: boom in seed 2' in lines
    assert 'run failed: smoke / crashy / seed 3: the worker process died' in lines
    assert len(list((tmp_path / 'cache').glob('*.json'))) == 2   # failed runs are not cached


@pytest.mark.requires_sumo
@pytest.mark.slow
def test_a_killed_driver_loses_no_finished_run_and_the_same_command_resumes(
        tmp_path, single_section_net, capsys):
    pytest.importorskip('ray')
    cache, out = tmp_path / 'cache', tmp_path / 'out'
    args = ['--scenario', 'smoke', '--controller', 'none', '--seeds', '1-4',
            '--duration-override', '300', '--warmup-override', '60', '--workers', '1',
            '--backend', 'ray', '--cache-dir', str(cache), '--out', str(out),
            '--no-progress']
    driver = subprocess.Popen([sys.executable, '-m', 'ftc_eval.cli', *args],
                              start_new_session=True, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 240
        while not list(cache.glob('*.json')) and time.monotonic() < deadline \
                and driver.poll() is None:
            time.sleep(0.2)
        assert driver.poll() is None, 'the evaluation ended before it could be killed'
        os.kill(driver.pid, signal.SIGKILL)
        driver.wait(30)
    finally:
        try:
            os.killpg(driver.pid, signal.SIGKILL)      # what the driver had started
        except ProcessLookupError:
            pass
    finished = {p.name for p in cache.glob('*.json')}
    assert 1 <= len(finished) < 4
    assert evaluate_main(args) == 0
    meta = json.loads((out / 'results.json').read_text())['meta']
    assert (meta['cached'], meta['ran'], meta['failed']) == (len(finished), 4 - len(finished),
                                                            0)
    assert meta['backend'] == 'Ray (local instance)'
    assert finished <= {p.name for p in cache.glob('*.json')}
    capsys.readouterr()


@pytest.mark.requires_sumo
@pytest.mark.slow
def test_training_tables_are_the_same_on_ray_and_local_processes(tmp_path,
                                                                single_section_net):
    pytest.importorskip('ray')
    text = open(load_agent_config().path, encoding='utf-8').read()
    cfg = tmp_path / 'agent.yaml'
    cfg.write_text(text.replace('scenario: training', 'scenario: smoke')
                   .replace('batch_episodes: 4', 'batch_episodes: 2'))
    tables = {}
    for name in backends.BACKENDS:
        out = tmp_path / f'{name}.npz'
        assert train_main(['--config', str(cfg), '--episodes', '4', '--workers', '2',
                           '--seed', '7', '--out', str(out), '--no-progress',
                           '--backend', name]) == 0
        tables[name] = load_qtable(out)
    local, ray = tables['local'], tables['ray']
    assert local.metadata['episodes'] == ray.metadata['episodes'] == 4
    assert len(local.table) > 0          # the second batch explored a learnt table
    for a, b in zip(local.table.to_arrays(), ray.table.to_arrays()):
        np.testing.assert_array_equal(a, b)
    assert local.metadata['mean_reward_per_batch'] == ray.metadata['mean_reward_per_batch']
    assert local.metadata['table_per_batch'] == ray.metadata['table_per_batch']


@pytest.mark.requires_sumo
@pytest.mark.slow
def test_the_online_loop_gives_the_same_runs_on_ray_and_local_processes(tmp_path):
    # one iteration of the paper's online loop (the ROS nodes in lockstep, recording a bag)
    pytest.importorskip('ray')
    from ftc_ros.ros.online_learning import iterate
    domain = int(os.environ['ROS_DOMAIN_ID'])
    runs = {}
    for j, name in enumerate(backends.BACKENDS):
        report = iterate(tmp_path / name, ['smoke'], 3, None, max_iterations=1,
                         tolerance=0.01, workers=1, base_domain=domain + 1 + j,
                         backend=Backend(name))
        assert (tmp_path / name / 'iter_0' / 'bag_smoke').is_dir()
        runs[name] = report['iterations'][0]['runs']
    assert runs['ray'] == runs['local'] and runs['local'][0]['trips'] > 300
