"""Worker processes that do not outlive the process that started them.

A pool's workers run one SUMO each. Ctrl-C reaches them with their parent (the terminal
signals the whole process group), but ``kill PID``, ``timeout`` or a job scheduler signals
the parent alone: killed without its clean-up, it would leave its workers simulating on,
each to the end of its run or episode, on cores the user believes free. Every local pool
of the project starts its workers with :func:`worker_init`.
"""
from __future__ import annotations

from collections.abc import Callable
import contextlib
import ctypes
import functools
import os
import signal
import sys

#: prctl(2) option: the signal the calling process gets when its parent exits (Linux).
PR_SET_PDEATHSIG = 1
#: libc on Linux (None elsewhere), loaded at import: a child between fork and exec calls
#: it without loading anything
LIBC = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith('linux') else None


def die_with_parent(signum: int) -> None:
    """Ask for ``signum`` when the process (thread) that started this one exits (Linux
    only; a no-op elsewhere)."""
    if LIBC is not None:
        LIBC.prctl(PR_SET_PDEATHSIG, int(signum), 0, 0, 0)


def worker_init(then: Callable[[], object] | None = None, parent_pid: int | None = None
                ) -> None:
    """Initialiser of a worker process: on Linux, ask for SIGTERM when the process that
    started it exits (``prctl(PR_SET_PDEATHSIG)``), and exit at once if it already has
    (``parent_pid``: the pid it was started by, ``os.getpid()`` in the parent); then call
    ``then``, the pool's own initialiser, if any. Elsewhere only ``then``."""
    if LIBC is not None:
        die_with_parent(signal.SIGTERM)
        if parent_pid is not None and os.getppid() != parent_pid:
            os._exit(1)     # the parent died before the request was made
    # Ctrl-C reaches the workers with their parent: they end at once and without a
    # traceback each (the parent says it was interrupted, once); a worker of a process
    # that ignores SIGINT (a background job) ignores it too
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        signal.signal(signal.SIGINT, _exit_interrupted)
    if then is not None:
        then()


def _exit_interrupted(signum, _frame) -> None:
    os._exit(128 + signum)


def stops_on_ctrl_c(prog: str, note: str = ''):
    """Decorator of a console script's ``main``: Ctrl-C (KeyboardInterrupt) ends it with
    one line on stderr (``'<prog>: interrupted<note>'``) and exit status 130 (128 +
    SIGINT), not a traceback; what it had saved stays."""
    def wrap(main: Callable[..., int]) -> Callable[..., int]:
        @functools.wraps(main)
        def run(*args, **kwargs) -> int:
            try:
                return main(*args, **kwargs)
            except KeyboardInterrupt:
                print(f'{prog}: interrupted{note}', file=sys.stderr)
                return 128 + signal.SIGINT
        return run
    return wrap


class WorkerLost(RuntimeError):
    """A work unit whose worker process died (a SUMO crash, a killed process or node)."""


@contextlib.contextmanager
def spawn_pool(workers: int, then: Callable[[], object] | None = None, *,
               lost: str = 'a worker process died (killed, or a SUMO crash)', **kwargs):
    """A ``concurrent.futures.ProcessPoolExecutor`` of ``workers`` spawned processes (one
    libsumo each), started with :func:`worker_init` (``then`` its own initialiser;
    ``kwargs`` to the executor, e.g. ``max_tasks_per_child``).  A worker that dies breaks
    the pool (``BrokenProcessPool`` from its futures: ``multiprocessing.Pool`` lost the
    task and waited for it without end).  On an error, Ctrl-C included, the tasks not yet
    started are cancelled and the pool is left without waiting for those under way (their
    workers end with this process).  A broken pool is raised as :class:`WorkerLost`
    (``lost`` its message) where a task's result is asked for within the pool."""
    import concurrent.futures as cf
    import multiprocessing
    before = set(multiprocessing.active_children())
    pool = cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context('spawn'),
                                  **pool_init(then), **kwargs)
    try:
        yield pool
    except cf.process.BrokenProcessPool:
        pool.shutdown(wait=False, cancel_futures=True)
        for worker in set(multiprocessing.active_children()) - before:
            worker.terminate()
        raise WorkerLost(lost) from None
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        for worker in set(multiprocessing.active_children()) - before:   # this pool's
            worker.terminate()     # else the interpreter's exit waits for their tasks
        raise
    pool.shutdown(wait=True)


def pool_init(then: Callable[[], object] | None = None) -> dict:
    """The ``initializer`` and ``initargs`` keyword arguments that start a pool's workers
    with :func:`worker_init` (call in the parent)."""
    return dict(initializer=worker_init, initargs=(then, os.getpid()))
