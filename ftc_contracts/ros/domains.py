"""Claims on ROS domain ids, so that two runs on one machine never share a domain.

Two ROS graphs in one domain hear each other's topics.  DDS discovery limited to localhost
reaches every process that shares the machine's network (its network namespace), whatever
its temporary folder or user; a claim has the same reach: on Linux an abstract Unix socket
(``\\0ftc-ros-<kind>-<id>``, bound by one process at a time in a network namespace, no file,
no permissions, gone with the last process that holds it), elsewhere an exclusive lock on
a file in ``/tmp`` (a fixed folder, not ``$TMPDIR``).

A claim can be handed to child processes (:meth:`DomainClaim.fileno` in ``pass_fds``): it
then holds until the last of them has exited, so that a run killed before its nodes have
stopped does not give its domain away to the next run while they still publish.
"""
from __future__ import annotations

import fcntl
import os
from pathlib import Path
import socket
import sys


class DomainClaim:
    """One process's claim on a domain id (a bound socket or a locked file); released by
    :meth:`release` or when every process holding it has exited."""

    def __init__(self, domain: int, handle):
        self.domain = domain
        self._handle = handle

    def fileno(self) -> int:
        """The claim's file descriptor, for ``subprocess.Popen(pass_fds=...)``."""
        return self._handle.fileno()

    def release(self) -> None:
        """Give the claim up (this process's hold; children given it keep theirs)."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None

    def __enter__(self) -> DomainClaim:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def claim_domain(domain: int, kind: str = 'domain') -> DomainClaim | None:
    """Claim ROS domain ``domain`` for this process, or None when another process on this
    machine holds the claim of that ``kind`` and id (``kind`` keeps apart the claims of
    different users of one id range, e.g. the tests' and bring-up's)."""
    name = f'ftc-ros-{kind}-{int(domain)}'
    if sys.platform.startswith('linux'):
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            sock.bind('\0' + name)
        except OSError:          # EADDRINUSE: held (by this process or another)
            sock.close()
            return None
        return DomainClaim(domain, sock)
    try:
        lock = open(Path('/tmp') / f'{name}.lock', 'a')
    except OSError:              # another user's lock file, say: treat the id as held
        return None
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        lock.close()
        return None
    os.set_inheritable(lock.fileno(), False)
    return DomainClaim(domain, lock)


def first_free(domains, kind: str = 'domain') -> DomainClaim | None:
    """A claim on the first id of ``domains`` that no other process holds, or None."""
    for d in domains:
        claim = claim_domain(d, kind)
        if claim is not None:
            return claim
    return None
