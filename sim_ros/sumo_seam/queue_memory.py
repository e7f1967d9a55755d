"""The drivers' queue memory: a longer time gap for a while after a queue (the memory
effect of Treiber and Helbing 2003), which makes a queue discharge with a capacity drop
(docs/CAPACITY.md, docs/CORRIDOR.md).

Units: time s, speed km/h (m/s inside).
"""
from __future__ import annotations

import math

from .programs import BLOCKER_PREFIX


class QueueMemory:
    """Which drivers remember a queue, on the given mainline edges; off until set."""

    def __init__(self, edges: list[str]):
        self._edges = edges
        #: (tau factor, hold s, jam speed m/s), or None when off
        self._memory: tuple[float, float, float] | None = None
        #: vehicle -> [last time it was in a queue s, its own tau s]
        self._remembering: dict[str, list[float]] = {}

    def set(self, ls, tau_factor: float, hold_s: float, jam_speed_kmh: float) -> None:
        """Switch the memory to these values (``tau_factor`` 1: off); the drivers who
        remember a queue get their own tau back."""
        values = (tau_factor, hold_s, jam_speed_kmh)
        if not all(math.isfinite(v) for v in values) or tau_factor < 1 or hold_s < 0 \
                or jam_speed_kmh <= 0:
            raise ValueError(f'queue memory needs tau_factor >= 1, hold_s >= 0 and '
                             f'jam_speed_kmh > 0, got {values}')
        # all still in the network (arrivals are dropped by forget)
        for vid, (_, tau) in self._remembering.items():
            ls.vehicle.setTau(vid, tau)
        self._remembering = {}
        self._memory = None if tau_factor == 1 else (tau_factor, hold_s, jam_speed_kmh / 3.6)

    def forget(self, vid: str) -> None:
        """An arrived vehicle."""
        self._remembering.pop(vid, None)

    def on_step(self, ls, now: float) -> None:
        """Once a simulated second: drivers below the jam speed on the edges whose mean
        speed is below twice that remember it; those ``hold_s`` past it forget."""
        if self._memory is None:
            return
        factor, hold_s, jam = self._memory
        remembering = self._remembering
        for edge in self._edges:
            if ls.edge.getLastStepVehicleNumber(edge) == 0 \
                    or ls.edge.getLastStepMeanSpeed(edge) >= 2 * jam:
                continue
            for vid in ls.edge.getLastStepVehicleIDs(edge):
                if ls.vehicle.getSpeed(vid) < jam and not vid.startswith(BLOCKER_PREFIX):
                    entry = remembering.get(vid)
                    if entry is not None:
                        entry[0] = now
                    else:
                        # the vehicle's own tau, kept to restore: setTau gives the vehicle
                        # a type of its own, so its type's tau is the changed one
                        tau = ls.vehicle.getTau(vid)
                        ls.vehicle.setTau(vid, factor * tau)
                        remembering[vid] = [now, tau]
        # (vehicles that left the network were dropped on arrival, by forget)
        expired = [vid for vid, (last, _) in remembering.items() if now - last > hold_s]
        for vid in expired:
            ls.vehicle.setTau(vid, remembering.pop(vid)[1])
