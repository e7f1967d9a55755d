"""Where the independent work units run: local worker processes (the default) or Ray tasks.

The work units are independent SUMO runs, one per process: the evaluation's runs
(``ftc_eval.harness.execute``) and the training episodes
(``ftc_ros.training.coordinated.run_episode``).  A :class:`Backend` names where they go:

* ``local`` (the default, no Ray needed): spawned worker processes on this machine, in
  pools of :func:`ftc_contracts.processes.spawn_pool` (a worker that dies breaks its pool:
  :class:`WorkerLost`).
* ``ray``: the same functions as Ray tasks, ``workers`` of them in flight
  (:func:`ray_tasks`).  Without an address a private local Ray instance is started on
  ``workers`` CPUs (no dashboard) and shut down at the end; with one (``host:port`` of a
  cluster's head, or ``auto``) the tasks go to that cluster.  A task whose worker process
  dies is retried :data:`RAY_RETRIES` times by Ray itself; after that it comes back as a
  :class:`WorkerLost`.

The results do not depend on the backend: a task gets the same arguments (its seed among
them) and runs the same code in a fresh or reused process, as it does locally.

The commands' ``--backend`` and ``--address`` options are :func:`add_arguments` and
:func:`from_arguments`; training takes the backend in ``TrainingOptions.backend``.  Ray is imported
only when a Ray backend starts (``pip install -r requirements-ray.txt``).
"""
from __future__ import annotations

import argparse
from collections.abc import Callable, Iterator, Sequence
import contextlib
import dataclasses
from dataclasses import dataclass
import importlib.util
import logging
import re
import socket

from ftc_contracts.processes import WorkerLost

#: The backend names of ``--backend``.
BACKENDS = ('local', 'ray')
#: How to install the optional Ray dependency.
RAY_INSTALL_HINT = 'pip install -r requirements-ray.txt'
#: Retries of a task whose worker process died (Ray's ``max_retries``): 3 attempts in all.
RAY_RETRIES = 2
#: How long to wait for a cluster's head to accept a connection, s.
CONNECT_TIMEOUT_S = 10.0
#: The port of a head given as ``host`` alone (Ray's default GCS port).
DEFAULT_RAY_PORT = 6379


class BackendError(RuntimeError):
    """A backend that cannot be used: a bad choice, Ray not installed, a cluster not reached."""


@dataclass(frozen=True)
class Backend:
    """Where the work units run.

    Attributes:
        name: ``local`` (worker processes on this machine) or ``ray``.
        address: A running Ray cluster (``host:port`` of its head, ``ray://host:port`` or
            ``auto``); None starts a local Ray instance.  Only with ``ray``.
    """

    name: str = 'local'
    address: str | None = None

    def __post_init__(self):
        if self.name not in BACKENDS:
            raise BackendError(f'--backend: unknown backend {self.name!r}; known: '
                               f'{", ".join(BACKENDS)}')
        if self.address is not None and self.name != 'ray':
            raise BackendError('--address names a Ray cluster: it needs --backend ray')

    @property
    def is_ray(self) -> bool:
        return self.name == 'ray'

    def describe(self) -> str:
        """'local processes', 'Ray (local instance)' or 'Ray at ADDRESS'."""
        if not self.is_ray:
            return 'local processes'
        return 'Ray (local instance)' if self.address is None else f'Ray at {self.address}'


#: The default: spawned worker processes on this machine.
LOCAL = Backend()


# -- Command-line options ----------------------------------------------------------------------

def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--backend`` and ``--address`` to a command's parser."""
    parser.add_argument('--backend', choices=BACKENDS, default='local',
                        help='where the runs go: local worker processes (default) or Ray '
                             f'tasks (needs Ray: {RAY_INSTALL_HINT})')
    parser.add_argument('--address', default=None,
                        help='with --backend ray: a running Ray cluster (host:port of its '
                             'head, or auto); default: a local Ray instance on --workers '
                             'CPUs')


def from_arguments(args: argparse.Namespace) -> Backend:
    """The backend of parsed ``--backend``/``--address``; raises :class:`BackendError` for
    a bad combination or a Ray backend without Ray installed."""
    backend = Backend(args.backend, args.address)
    check_available(backend)
    return backend


def check_available(backend: Backend) -> None:
    """Raise :class:`BackendError` when ``backend`` needs Ray and Ray is not installed."""
    if backend.is_ray and not _ray_installed():
        raise BackendError(f'--backend ray needs Ray, which is not installed: '
                           f'{RAY_INSTALL_HINT}')


# -- Ray ---------------------------------------------------------------------------------------

def _ray_installed() -> bool:
    try:
        return importlib.util.find_spec('ray') is not None
    except ValueError:                  # sys.modules['ray'] is None: its import is blocked
        return False


def _import_ray():
    try:
        import ray
    except ImportError as exc:
        raise BackendError(f'--backend ray needs Ray ({exc}): {RAY_INSTALL_HINT}') from None
    return ray


def _probe(address: str) -> None:
    """Raise :class:`BackendError` unless the head at ``address`` accepts a TCP connection
    within :data:`CONNECT_TIMEOUT_S` (Ray itself waits minutes for an unreachable head)."""
    if address == 'auto':
        return                          # Ray looks for a cluster on this machine, at once
    hostport = address.split('://', 1)[1] if '://' in address else address
    host, sep, port = hostport.rpartition(':')
    if not sep:
        host, port = hostport, str(DEFAULT_RAY_PORT)
    try:
        number = int(port)
    except ValueError:
        raise BackendError(f'--address {address}: not host:port') from None
    try:
        socket.create_connection((host.strip('[]'), number), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise BackendError(f'--address {address}: no Ray cluster reached '
                           f'({exc.strerror or exc})') from None
    _probe_ray(address)


#: How long a trial connection to a head that accepts TCP may take, s: a port that is not a
#: Ray head's (a dashboard's, another server's) kept ray.init retrying for minutes.
RAY_PROBE_TIMEOUT_S = 45.0
#: Ray's own waits for a head's GCS in the trial connection, s (its defaults are 60 s and
#: more; on their expiry Ray ends the process, which is why the trial runs in a child).
_RAY_PROBE_ENV = {'RAY_gcs_rpc_server_connect_timeout_s': '5',
                  'RAY_gcs_rpc_server_reconnect_timeout_s': '5',
                  'RAY_gcs_server_request_timeout_seconds': '5'}


def _probe_ray(address: str) -> None:
    """Raise :class:`BackendError` unless a Ray driver connects to ``address`` in a child
    process within :data:`RAY_PROBE_TIMEOUT_S` (then this process connects for good)."""
    import os
    import subprocess
    import sys
    code = ('import logging, sys, ray; ray.init(address=sys.argv[1], '
            'logging_level=logging.ERROR); ray.shutdown()')
    try:
        done = subprocess.run([sys.executable, '-c', code, address], capture_output=True,
                              text=True, timeout=RAY_PROBE_TIMEOUT_S,
                              env=dict(os.environ, **_RAY_PROBE_ENV))
    except subprocess.TimeoutExpired:
        raise BackendError(f'--address {address}: no Ray cluster answered within '
                           f'{RAY_PROBE_TIMEOUT_S:g} s (a port that is not a Ray head\'s?)'
                           ) from None
    if done.returncode != 0:
        said = [line for line in (done.stderr + done.stdout).splitlines() if line.strip()]
        why = next((line for line in reversed(said) if 'Error' in line or 'Failed' in line),
                   said[-1] if said else f'exit status {done.returncode}')
        why = re.sub(r'^\[[^]]*\]\s*(\S+:\d+:\s*)?', '', why.strip())   # Ray's log prefix
        raise BackendError(f'--address {address}: not a Ray cluster that answers '
                           f'({" ".join(why.split())[:160]})')


class RayTasks:
    """Functions run as Ray tasks on a connected Ray instance, ``workers`` in flight.

    Each task asks for one CPU.  With ``fresh_process`` every task gets a new worker
    process (Ray's ``max_calls=1``), as the evaluation's local pool does; otherwise Ray
    reuses its workers, as the training loop's pool does.
    """

    def __init__(self, ray, workers: int, fresh_process: bool):
        self._ray = ray
        self.workers = workers
        self._options = dict(num_cpus=1, max_retries=RAY_RETRIES,
                             max_calls=1 if fresh_process else 0)

    def as_completed(self, fn: Callable, items: Sequence, *, shared: str | None = None
                     ) -> Iterator[tuple[int, object]]:
        """Run ``fn(item)`` for every item; yield ``(index, result)`` as each finishes.

        ``result`` is what ``fn`` returned, or a :class:`WorkerLost` when the task's worker
        died on every attempt.  An exception raised by ``fn`` is raised here (Ray's
        ``RayTaskError``, also an instance of the original exception's class).  Tasks not
        yet finished when the caller stops are cancelled.

        ``shared`` names a field of the items (dataclasses) that holds one object for all
        of them (a batch's frozen Q-table): it is serialised into Ray's object store once
        (``ray.put``) and each task gets it back in place of the field, instead of a copy
        inside every task's arguments (:func:`split_shared`).
        """
        ray = self._ray
        if shared is None:
            remote = ray.remote(**self._options)(fn)

            def submit(item):
                return remote.remote(item)
        else:
            value, stripped = split_shared(items, shared)
            items = stripped
            value_ref = ray.put(value)
            remote = ray.remote(**self._options)(_call_with_shared)

            def submit(item):
                return remote.remote(fn, shared, item, value_ref)
        queue = iter(enumerate(items))
        pending: dict = {}

        def top_up():
            while len(pending) < self.workers:
                nxt = next(queue, None)
                if nxt is None:
                    return
                pending[submit(nxt[1])] = nxt[0]

        try:
            top_up()
            while pending:
                [ref], _ = ray.wait(list(pending), num_returns=1)
                index = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayTaskError:
                    raise
                except ray.exceptions.RayError as exc:
                    first_line = str(exc).strip().splitlines()[0] if str(exc).strip() else ''
                    result = WorkerLost('the worker process died (a SUMO crash, a killed '
                                        f'process or a lost node) on '
                                        f'{RAY_RETRIES + 1} attempts: {type(exc).__name__}'
                                        + (f': {first_line}' if first_line else ''))
                top_up()
                yield index, result
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)

    def map(self, fn: Callable, items: Sequence, *, shared: str | None = None) -> list:
        """``[fn(item) for item in items]`` as Ray tasks, in the items' order; raises what a
        task raised, or :class:`WorkerLost`.  ``shared``: as in :meth:`as_completed`."""
        results: list = [None] * len(items)
        for index, result in self.as_completed(fn, items, shared=shared):
            if isinstance(result, WorkerLost):
                raise result
            results[index] = result
        return results


def split_shared(items: Sequence, field: str) -> tuple[object, list]:
    """(the object every item holds in ``field``, the items with ``field`` None).

    Raises:
        ValueError: No items, or items that do not all hold the same object there.
    """
    if not items:
        raise ValueError(f'no items to share {field!r} between')
    value = getattr(items[0], field)
    if any(getattr(item, field) is not value for item in items):
        raise ValueError(f'the items do not all hold the same {field!r}')
    return value, [dataclasses.replace(item, **{field: None}) for item in items]


def _call_with_shared(fn: Callable, field: str, item, value):
    """``fn(item)`` with ``value`` (resolved by Ray from the object store) put back in
    ``field``."""
    return fn(dataclasses.replace(item, **{field: value}))


@contextlib.contextmanager
def ray_tasks(backend: Backend, workers: int, *,
              fresh_process: bool = False) -> Iterator[RayTasks]:
    """Connect to Ray for ``backend`` and yield a :class:`RayTasks`; disconnect at the end.

    Without an address a local Ray instance on ``workers`` CPUs is started (quiet, no
    dashboard) and shut down at the end; a Ray connection this process already has is
    used as it is and left open.  Raises :class:`BackendError`, before any task, when Ray
    is missing or the cluster is not reached.
    """
    if not backend.is_ray:
        raise BackendError(f'ray_tasks needs a Ray backend, got {backend.name!r}')
    if workers < 1:
        raise BackendError(f'--workers must be >= 1, got {workers}')
    ray = _import_ray()
    started_here = False
    if not ray.is_initialized():
        if backend.address is None:
            kwargs = dict(address='local', num_cpus=workers, include_dashboard=False)
        else:
            _probe(backend.address)
            kwargs = dict(address=backend.address)
        try:
            ray.init(logging_level=logging.ERROR, **kwargs)
        except (ConnectionError, RuntimeError, ValueError, ray.exceptions.RayError) as exc:
            lines = str(exc).strip().splitlines()
            raise BackendError(f'{backend.describe()}: {lines[0] if lines else exc!r}') \
                from None
        started_here = True
    try:
        yield RayTasks(ray, workers, fresh_process)
    finally:
        if started_here:
            ray.shutdown()
