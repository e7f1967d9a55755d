"""Every vehicle of a run, counted: when it wanted to enter, entered and left, its class and
its free-flow time, and the teleports (docs/CORRIDOR.md, "Every vehicle counted").

Units: time s.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from ..network import Layout
from .programs import BLOCKER_PREFIX

#: The classes of vehicle the corridor's totals are split by.
CLASSES = ('mainline', 'entry_offramp', 'onramp', 'arterial')
#: The route of the freeway mainline flow (``sim_ros.demand.MAINLINE_FLOW_ID``).
MAINLINE_ROUTE = 'r_mainline'


def in_window(scheduled_s: float, window_s: tuple[float, float]) -> bool:
    """Whether a vehicle scheduled to enter at ``scheduled_s`` belongs to the cohort of the
    measurement window [start, end), s (the one rule the seam and the metrics share)."""
    return window_s[0] - 1e-9 <= scheduled_s < window_s[1] - 1e-9


@dataclass
class Passage:
    """One vehicle's passage through the network (times s).

    Attributes:
        vehicle: SUMO id.
        kind: One of :data:`CLASSES`: freeway entry to exit, freeway entry to an off-ramp,
            entered the freeway at an on-ramp, or arterial only.
        scheduled_s: When it wanted to enter (its departure in the demand).
        depart_s: When SUMO inserted it (``scheduled_s`` + the insertion wait).
        free_s: Its route from where it was inserted at the speed limits in force at the
            start of the run.
        arrive_s: When it left (NaN while under way).
        teleports: How often SUMO teleported it.
        loss_s: While under way: its delay so far (time since ``scheduled_s`` less the
            part of its route driven, at the start's limits), s, as of the last
            :meth:`Ledger.update_open`; NaN once it has left.
        offramp: The section whose off-ramp it leaves the freeway by (0: none).
    """

    vehicle: str
    kind: str
    scheduled_s: float
    depart_s: float
    free_s: float
    arrive_s: float = math.nan
    teleports: int = 0
    loss_s: float = math.nan
    offramp: int = 0


def route_kind(route_id: str, edges: list[str], layout: Layout) -> str:
    """The class of a route (one of :data:`CLASSES`)."""
    if route_id == MAINLINE_ROUTE:
        return 'mainline'
    if layout.entry_edge is not None and edges and edges[0] == layout.entry_edge:
        return 'entry_offramp'
    onramps = {s.onramp for s in layout.sections if s.onramp}
    if onramps.intersection(edges):
        return 'onramp'
    return 'arterial'


class Ledger:
    """The passages of every vehicle, and the open ones of the measurement window.

    Args:
        layout: The network's layout (its entry edge and on-ramps classify the routes).
        window_s: (start, end) of the measurement window, s: the vehicles scheduled to
            enter in it are the cohort the complete-cohort metrics count.
    """

    def __init__(self, layout: Layout, window_s: tuple[float, float]):
        self._layout = layout
        self.window_s = window_s
        self.passages: dict[str, Passage] = {}
        self.teleports = 0
        #: cohort vehicles inserted and not yet arrived
        self.cohort_open = 0
        self._routes: dict[str, tuple[str, float, float, int]] = {}
        #: route id -> the free-flow time before each of its edges and each edge's limit
        #: (s, m/s), for the delay so far of a vehicle under way
        self._route_clock: dict[str, tuple[list[float], list[float]]] = {}
        self._offramps = {s.offramp: s.index for s in layout.sections if s.offramp}

    def start(self, ls, dt: float) -> None:
        """Classify the routes and time them at the speed limits (step ``dt``, s)."""
        self._dt = dt
        for rid in ls.route.getIDList():
            edges = list(ls.route.getEdges(rid))
            if not edges:
                continue
            speeds = [ls.lane.getMaxSpeed(f'{e}_0') for e in edges]
            before = [0.0]
            for e, v in zip(edges, speeds):
                before.append(before[-1] + ls.lane.getLength(f'{e}_0') / v)
            free, first_speed = before[-1], speeds[0]
            self._route_clock[rid] = (before, speeds)
            offramp = next((self._offramps[e] for e in edges if e in self._offramps), 0)
            self._routes[rid] = (route_kind(rid, edges, self._layout), free, first_speed,
                                 offramp)

    def update_open(self, ls) -> None:
        """Give each vehicle still under way its delay so far (``Passage.loss_s``): its
        time since its scheduled entry less the part of its route it has driven, at the
        limits a finished trip is timed at (those in force at the start of the run), so
        that a lowered limit is delay for it as for a finished trip.  A vehicle on a
        junction's internal lane counts the edge it left as driven."""
        now = ls.simulation.getTime()
        for p in self.passages.values():
            if not math.isnan(p.arrive_s):
                continue
            clock = self._route_clock.get(ls.vehicle.getRouteID(p.vehicle))
            road = ls.vehicle.getRoadID(p.vehicle)
            if clock is None or not road:   # a route made later, or mid-teleport: SUMO's
                p.loss_s = ls.vehicle.getTimeLoss(p.vehicle) + (p.depart_s - p.scheduled_s)
                continue
            before, speeds = clock
            i = ls.vehicle.getRouteIndex(p.vehicle)
            on_edge = not road.startswith(':')
            driven = before[i] + ls.vehicle.getLanePosition(p.vehicle) / speeds[i] \
                if on_edge else before[i + 1]
            inserted_at = before[-1] - p.free_s   # the route before its insertion point
            p.loss_s = (now - p.scheduled_s) - (driven - inserted_at)

    def waiting(self, ls, now: float) -> list[Passage]:
        """The vehicles still waiting to be inserted at ``now`` (s), as passages that have
        not begun: scheduled when they wanted to enter, the whole wait so far their delay
        (``loss_s``), no insertion (``depart_s`` NaN)."""
        out = []
        for vid in ls.simulation.getPendingVehicles():
            if vid.startswith(BLOCKER_PREFIX):
                continue
            kind, _free, _speed, offramp = self._routes.get(
                ls.vehicle.getRouteID(vid), ('arterial', math.nan, math.nan, 0))
            scheduled = now - ls.vehicle.getDepartDelay(vid)   # its wait so far
            out.append(Passage(vid, kind, scheduled, math.nan, math.nan,
                               loss_s=now - scheduled, offramp=offramp))
        return out

    def in_cohort(self, p: Passage) -> bool:
        return in_window(p.scheduled_s, self.window_s)

    def on_step(self, ls, now: float) -> None:
        """Every step: departures, arrivals and the teleports that started."""
        for vid in ls.simulation.getDepartedIDList():
            if vid.startswith(BLOCKER_PREFIX):
                continue
            rid = ls.vehicle.getRouteID(vid)
            kind, free, first_speed, offramp = self._routes.get(
                rid, ('arterial', math.nan, math.nan, 0))
            depart = ls.vehicle.getDeparture(vid)
            p = Passage(vid, kind, depart - ls.vehicle.getDepartDelay(vid), depart,
                        free - ls.vehicle.getLanePosition(vid) / first_speed,
                        offramp=offramp)
            self.passages[vid] = p
            if self.in_cohort(p):
                self.cohort_open += 1
        for vid in ls.simulation.getArrivedIDList():
            p = self.passages.get(vid)
            if p is not None:
                p.arrive_s = now - self._dt   # SUMO's arrival time: the step it began
                if self.in_cohort(p):
                    self.cohort_open -= 1
        if ls.simulation.getStartingTeleportNumber():
            for vid in ls.simulation.getStartingTeleportIDList():
                self.teleports += 1
                p = self.passages.get(vid)
                if p is not None:
                    p.teleports += 1
