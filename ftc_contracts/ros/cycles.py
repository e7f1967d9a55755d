"""Messages held by the control cycle they are for, until a node has what a cycle needs.

A node that answers a cycle from several topics (the agent: the section state, the signal
plan and the intersection state; the planner: the section and intersection states) gets
them in any order, and the simulator re-sends a cycle's state while it waits.  Each topic's
messages are held here by their ``time_s`` (the simulation time of the cycle, s), and the
node joins the cycle once each topic has it.  Pure Python, no ROS.
"""
from __future__ import annotations

from typing import Any


class ByCycle:
    """One topic's decoded messages by cycle time (s)."""

    def __init__(self):
        self._held: dict[float, Any] = {}

    def put(self, t: float, value: Any, *, latest_only: bool = False) -> None:
        """Hold ``value`` for cycle ``t``; ``latest_only``: and drop those of earlier
        cycles (a topic of which only the latest is ever used)."""
        self._held[t] = value
        if latest_only:
            self.drop_before(t)

    def __contains__(self, t: float) -> bool:
        return t in self._held

    def pop(self, t: float, default: Any = None) -> Any:
        """The value of cycle ``t``, no longer held (``default`` when none is)."""
        return self._held.pop(t, default)

    def drop_before(self, t: float) -> None:
        """Drop what is held for the cycles before ``t`` (answered, or passed)."""
        for old in [k for k in self._held if k < t]:
            del self._held[old]

    def latest_at(self, t: float, default: Any = None) -> Any:
        """The value of cycle ``t``, else of the latest cycle before it, else ``default``."""
        if t in self._held:
            return self._held[t]
        older = [k for k in self._held if k <= t]
        return self._held[max(older)] if older else default

    def times(self) -> list[float]:
        """The cycles held, in order."""
        return sorted(self._held)

    def __len__(self) -> int:
        return len(self._held)
