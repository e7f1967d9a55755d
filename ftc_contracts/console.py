"""How the console scripts and nodes report on stderr: one line per problem.

A failure reads ``<prog>: error: <message>``, the form argparse gives a usage error, so
that a script's every failure reads the same whether its arguments or its input were wrong;
a warning (the run goes on) reads ``<prog>: warning: <message>``, and a note (nothing is
wrong, but the user may not expect it) ``<prog>: note: <message>``. The message names the
file, key, field or option at fault.
"""
from __future__ import annotations

import sys

__all__ = ['error', 'note', 'warning']


def error(prog: str, message: str) -> None:
    """Print ``<prog>: error: <message>`` on stderr (the caller picks the exit status)."""
    print(f'{prog}: error: {message}', file=sys.stderr, flush=True)


def warning(prog: str, message: str) -> None:
    """Print ``<prog>: warning: <message>`` on stderr (the run goes on)."""
    print(f'{prog}: warning: {message}', file=sys.stderr, flush=True)


def note(prog: str, message: str) -> None:
    """Print ``<prog>: note: <message>`` on stderr: what the run did or left out that the
    user may not expect (nothing is wrong)."""
    print(f'{prog}: note: {message}', file=sys.stderr, flush=True)
