"""The controller contract: what a freeway controller is told, sees and answers.

A controller gets a :class:`ControlLayout` when a run starts, then each control cycle the
section and intersection readings (:mod:`ftc_contracts.readings`) and the signal states
(:mod:`ftc_contracts.signals`), and answers :class:`Commands`. The actuator ranges of the
paper's corridor are defined here, once, for the agent, the baselines and the command checks.

Units: time s, speed km/h, length m.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from .readings import IntersectionReading, SectionReading
from .signals import IntersectionSignalState

#: Control cycle T of the agent, s.
CONTROL_CYCLE_S = 30.0
#: Speed-limit range and step of the VSL signs, km/h.
SPEED_LIMIT_MIN_KMH = 60.0
SPEED_LIMIT_MAX_KMH = 100.0
SPEED_LIMIT_STEP_KMH = 10.0
#: Ramp-meter green time, s (fixed).
RM_GREEN_S = 3.0
#: Ramp-meter red times, s; 0 means the meter is off.
RM_RED_S: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)


def check_controllable(control_period_s: float, meter_green_s: float,
                       freeway_speed_kmh: float) -> None:
    """Refuse a run whose settings the controllers' fixed constants contradict: their
    cycle T, their meters' green and the top of their speed-limit range (a freeway at 80
    km/h would refuse every +10 km/h and run on fail-safe; one at 120 would never be
    signed above 100).

    Raises:
        ValueError: Naming the setting and the constant it must equal.
    """
    for name, value, fixed in (
            ('simulation.control_period_s', control_period_s, CONTROL_CYCLE_S),
            ('simulation.meter_green_s', meter_green_s, RM_GREEN_S),
            ('the freeway speed_limit_kmh', freeway_speed_kmh, SPEED_LIMIT_MAX_KMH)):
        if value != fixed:
            raise ValueError(f'{name} {value:g}: the controllers are built for {fixed:g} '
                             f'(ftc_contracts.control; speed limits '
                             f'{SPEED_LIMIT_MIN_KMH:g}-{SPEED_LIMIT_MAX_KMH:g} km/h, a '
                             f'{CONTROL_CYCLE_S:g} s cycle, a {RM_GREEN_S:g} s meter green); '
                             'only no control runs with another')


@dataclass(frozen=True)
class SectionCommand:
    """Commands for one freeway section for the next control cycle (None = unchanged)."""

    speed_limit_kmh: float | None = None
    ramp_red_s: float | None = None
    lc_advice: bool | None = None


@dataclass(frozen=True)
class Commands:
    """A controller's answer for the next cycle: per-section commands by section index, and
    the corridor-wide ones (None = unchanged)."""

    sections: dict[int, SectionCommand] = field(default_factory=dict)
    incident_lc_advice: bool | None = None
    #: limit v0 of the upstream VSL zone, km/h, over its last ``upstream_length_m`` (L0, m;
    #: None: the whole zone)
    upstream_speed_kmh: float | None = None
    upstream_length_m: float | None = None


@dataclass(frozen=True)
class ControlledSection:
    """A freeway section as a controller sees it (lengths m)."""

    index: int
    length_m: float
    lanes: int              # mainline lanes, without auxiliary lanes
    has_onramp: bool
    has_offramp: bool
    intersection: int       # the intersection beside it (1-based)


@dataclass(frozen=True)
class ControlLayout:
    """What a controller is told when a run starts: its sections, the warm-up (s; the
    decisions taken in it are not learnt) and the run's seed.

    The in-process runner builds it from the network (``sim_ros.runner.control_layout``),
    the agent node from the layout and scenario topics. Controllers read nothing else of
    the run.
    """

    sections: tuple[ControlledSection, ...]
    warmup_s: float = 0.0
    seed: int = 0


class Controller(Protocol):
    """A freeway controller: told the layout once, then asked each control cycle."""

    name: str

    def reset(self, layout: ControlLayout) -> None: ...

    def act(self, time_s: float, sections: list[SectionReading],
            intersections: list[IntersectionReading],
            signals: tuple[IntersectionSignalState, ...]) -> Commands: ...


class NoControl:
    """No freeway control: VSL, LC advice and ramp metering all inactive."""

    name = 'none'

    def reset(self, layout: ControlLayout) -> None:
        pass

    def act(self, time_s, sections, intersections, signals) -> Commands:
        return Commands()
