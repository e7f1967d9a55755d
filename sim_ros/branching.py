"""Branches of a running simulation: forked copies of this process that continue it.

libsumo runs SUMO inside this process, so a ``fork`` copies the simulation's whole state with
it: the vehicles, their random number streams, the insertion queue, the seam's and the
controller's Python state. A branch made at a control cycle therefore sees exactly the
traffic the run would have seen, until it does something else (common random numbers
without replaying the run up to the point). SUMO's own ``saveState``/``loadState`` does not
give that here: a load drops the vehicles waiting to enter, and two loads of one state part
at the next step.

Use it around a run whose hooks split it::

    with Branches() as branches:
        def on_cycle(sim, sections, intersections):
            if sim.time_s == at_s and branches.split():   # in the branch from here on
                ...change what the branch does...
            if branches.in_branch and sim.time_s >= stop_s:
                branches.finish(result)                   # the branch ends here
        run(setup, controller, RunHooks(on_cycle=on_cycle))
        ...                                               # only the run itself gets here
    results = branches.results

Each branch runs while its run waits (one at a time), and ends with :meth:`Branches.finish`;
what it passes there is pickled back to the run. A branch that raises, or that leaves the
``with`` block without finishing, is reported to the run as :class:`BranchError`. POSIX
only (``os.fork``); the branches must not write files the run also writes.
"""
from __future__ import annotations

import os
import pickle
import traceback


class BranchError(RuntimeError):
    """A branch failed: it raised, or it ended without :meth:`Branches.finish`."""


class Branches:
    """Fork branches off a running simulation and collect what they finish with.

    Attributes:
        results: What each branch passed to :meth:`finish`, in the order of the splits
            (in the run; in a branch, those split before it).
        in_branch: True in a branch, False in the run.
    """

    def __init__(self):
        self.results: list = []
        self.in_branch = False
        self._pipe: int | None = None   # in a branch: the write end back to the run

    def __enter__(self) -> Branches:
        return self

    def split(self) -> bool:
        """Fork a branch here; True in the branch, False in the run, once the branch has
        finished (its result appended to :attr:`results`)."""
        if self.in_branch:
            raise BranchError('a branch cannot split: split in the run')
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:
            os.close(read)
            self.in_branch, self._pipe = True, write
            return True
        os.close(write)
        with os.fdopen(read, 'rb') as f:
            data = f.read()
        _, status = os.waitpid(pid, 0)
        n = len(self.results) + 1
        if not data:
            raise BranchError(f'branch {n} ended with status {status} and sent nothing')
        ok, value = pickle.loads(data)
        if not ok:
            raise BranchError(f'branch {n} failed:\n{value}')
        self.results.append(value)
        return False

    def finish(self, result) -> None:
        """In a branch: send ``result`` to the run and end the branch's process."""
        if not self.in_branch:
            raise BranchError('finish() is for a branch; the run goes on')
        self._send((True, result), 0)

    def _send(self, message, status: int) -> None:
        try:
            try:
                data = pickle.dumps(message)
            except Exception:
                data, status = pickle.dumps((False, traceback.format_exc())), 1
            with os.fdopen(self._pipe, 'wb') as f:
                f.write(data)
        finally:
            os._exit(status)   # no clean-up: the run owns SUMO, the files and the workers

    def __exit__(self, kind, exc, tb) -> bool:
        if self.in_branch:
            text = (''.join(traceback.format_exception(kind, exc, tb)) if exc is not None
                    else 'the branch left the run without finish()')
            self._send((False, text), 1)
        return False
