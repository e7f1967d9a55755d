"""The signal planner's contract: approaches, movements, plans and estimated demands.

What the arterial planner publishes and the freeway agent reads of the signals
(docs/INTERFACES.md). Units: demands veh/h, times s.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
import numbers

APPROACHES: tuple[str, ...] = ('E', 'S', 'W', 'N')
"""Approach names, by direction of travel (see docs/SIGNALS.md)."""

MOVEMENTS: tuple[str, ...] = ('l', 't', 'r')
"""Movement names: left, through, right."""

N_PHASES = 5
"""Number of phases of the paper's default signal plan."""


class PlannerInputError(ValueError):
    """Invalid planner input; the message names the intersection and approach at fault."""


def where(intersection: int | None, approach: str | None = None) -> str:
    """Return a message prefix such as ``"intersection 3, approach 'W': "``."""
    parts = []
    if intersection is not None:
        parts.append(f'intersection {intersection}')
    if approach is not None:
        parts.append(f'approach {approach!r}')
    return (', '.join(parts) + ': ') if parts else ''


def check_value(value, what: str, prefix: str, *, allow_zero: bool = True) -> float:
    """Return ``value`` as a float; raise if it is missing, not real, NaN/inf or negative."""
    if value is None:
        raise PlannerInputError(f'{prefix}{what} is missing (None)')
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise PlannerInputError(f'{prefix}{what} must be a real number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise PlannerInputError(f'{prefix}{what} must be finite, got {value}')
    if value < 0.0 or (value == 0.0 and not allow_zero):
        bound = '>= 0' if allow_zero else '> 0'
        raise PlannerInputError(f'{prefix}{what} must be {bound}, got {value:g}')
    return value


@dataclass(frozen=True)
class ApproachDemands:
    """Estimated demands of the four approaches of one intersection [veh/h].

    ``demands['W']`` reads one approach by its name in :data:`APPROACHES`.
    """

    eastbound_veh_h: float
    southbound_veh_h: float
    westbound_veh_h: float
    northbound_veh_h: float

    def __post_init__(self):
        for approach, name in zip(APPROACHES, _DEMAND_FIELDS):
            value = check_value(getattr(self, name), 'demand', where(None, approach))
            object.__setattr__(self, name, value)

    def __getitem__(self, approach: str) -> float:
        """Return the demand [veh/h] of ``approach`` ('E', 'S', 'W' or 'N')."""
        try:
            return getattr(self, _DEMAND_FIELDS[APPROACHES.index(approach)])
        except ValueError:
            raise KeyError(approach) from None

    @classmethod
    def from_mapping(cls, demands_veh_h: Mapping[str, float],
                     intersection: int | None = None) -> ApproachDemands:
        """Build from ``{'E': .., 'S': .., 'W': .., 'N': ..}`` [veh/h]."""
        if not isinstance(demands_veh_h, Mapping):
            raise PlannerInputError(
                f'{where(intersection)}demands must be a mapping approach -> veh/h, '
                f'got {demands_veh_h!r}')
        for approach in APPROACHES:
            if approach not in demands_veh_h:
                raise PlannerInputError(f'{where(intersection, approach)}demand is missing')
        return cls(*(
            check_value(demands_veh_h[a], 'demand', where(intersection, a))
            for a in APPROACHES))

    def as_dict(self) -> dict:
        """Return ``{'E': .., 'S': .., 'W': .., 'N': ..}`` [veh/h]."""
        return {a: self[a] for a in APPROACHES}

    def as_tuple(self) -> tuple[float, float, float, float]:
        """Return the demands [veh/h] in :data:`APPROACHES` order (E, S, W, N)."""
        return tuple(self[a] for a in APPROACHES)


_DEMAND_FIELDS = ('eastbound_veh_h', 'southbound_veh_h', 'westbound_veh_h',
                  'northbound_veh_h')


@dataclass(frozen=True)
class SignalPlan:
    """Fixed-time plan of one intersection for the next cycle.

    Attributes:
        cycle_s: cycle Tc [s].
        greens_s: greens of phases 1..5 [s]; they sum to ``Tc - Tl``.
        dominant_phase: n_p in 1..5, the phase with the longest green (ties: lowest).
        flow_ratios: flow ratios Y1..Y5 [-].
        y_total: their sum Y [-]; >= 1 means oversaturated.
        offset_s: offset [s]; always 0 in the paper.
    """

    cycle_s: float
    greens_s: tuple[float, ...]
    dominant_phase: int
    flow_ratios: tuple[float, ...]
    y_total: float
    offset_s: float = 0.0


@dataclass(frozen=True)
class IntersectionSignalState:
    """Plan and estimated approach demands of intersection ``index`` (1-based)."""

    index: int
    plan: SignalPlan
    estimated: ApproachDemands
