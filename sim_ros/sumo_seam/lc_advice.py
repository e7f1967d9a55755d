"""Lane-change advice: the LC zones upstream of the on-ramp merges and of the incident,
and the advice given to the drivers in them (advice, not an order: docs/CORRIDOR.md).

Units: time s, length m.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..network import Layout
from .programs import BLOCKER_PREFIX

#: Length of the LC-advice zone upstream of a merge or an incident (the paper's d_LC), m.
LC_ZONE_M = 800.0
#: How long one lane-change advice holds, s; it is renewed while the vehicle is in the zone.
LC_ADVICE_HOLD_S = 3.0
#: SUMO lane-change mode of an advised driver: SUMO's default (1621) but for the advice, a
#: TraCI request, which the driver follows into a safe gap without braking to make one
#: (bits 9-8 = 11; the default 10 brakes, and every driver in the lane braking at once
#: makes stops of its own). Advice, not an order: docs/CORRIDOR.md.
LC_ADVICE_MODE = 0b0111_0101_0101


@dataclass(frozen=True)
class LcZone:
    """An LC-advice zone: the right (or closed) lane over LC_ZONE_M upstream of an edge."""
    end_edge: str                          #: the merge or incident edge the zone leads to
    lanes: list[tuple[str, int]]           #: (lane id, target lane index), downstream first


class LcAdvice:
    """The advice switched on per section (its merge zone) and at the incident, enforced
    once a simulated second on the drivers in the zones who pass the zone's end."""

    def __init__(self, layout: Layout, lanes: dict[str, int]):
        self._layout = layout
        self._lanes = lanes
        self._on = [False] * len(layout.sections)
        #: section index -> the zone upstream of its merge (set at start)
        self.zones: dict[int, LcZone] = {}
        self._incident_on = False
        #: the incident's zone while the incident is on, else None
        self._incident_zone: LcZone | None = None
        #: vehicles given LC_ADVICE_MODE (once each), and the edges of the route of each
        #: vehicle met in an advice zone; both until it arrives
        self._advised: set[str] = set()
        self._routes: dict[str, frozenset[str]] = {}

    def start(self, ls) -> None:
        """Build the merge zones (needs the lane lengths)."""
        self.zones = {sec.index: LcZone(sec.merge_edge,
                                        self._zone_upstream(ls, sec.merge_edge, lane=0))
                      for sec in self._layout.sections if sec.merge_edge}

    def set_section(self, pos: int, on: bool) -> None:
        """Advice at the merge of section ``pos`` (0-based) on or off."""
        self._on[pos] = on

    def set_incident(self, on: bool) -> None:
        """Advice at the incident on or off (in force while the incident is on)."""
        self._incident_on = on

    def open_incident_zone(self, ls, edge: str, lane: int) -> None:
        """The incident started on ``lane`` of ``edge``: its zone includes that edge."""
        self._incident_zone = LcZone(edge, self._zone_upstream(ls, edge, lane=lane,
                                                               include=True))

    def close_incident_zone(self) -> None:
        self._incident_zone = None

    def forget(self, vid: str) -> None:
        """An arrived vehicle."""
        self._routes.pop(vid, None)
        self._advised.discard(vid)

    def _zone_upstream(self, ls, edge: str, lane: int, include: bool = False
                       ) -> list[tuple[str, int]]:
        """(lane id, target lane index) pairs within LC_ZONE_M upstream of ``edge``.

        ``lane`` is a mainline lane index; on edges with an auxiliary lane on the right
        (deceleration/acceleration lanes) the same mainline lane has index + 1."""
        main = self._layout.mainline_edges()
        idx = main.index(edge)
        n = self._layout.sections[0].lanes if self._layout.sections else 1
        zone, total = [], 0.0
        j = idx if include else idx - 1
        while j >= 0 and total < LC_ZONE_M:
            e = main[j]
            off = self._lanes[e] - n
            target = lane + 1 if lane + 1 < n else lane - 1
            zone.append((f'{e}_{lane + off}', target + off))
            total += ls.lane.getLength(f'{e}_{lane + off}')
            j -= 1
        return zone

    def on_step(self, ls) -> None:
        """Once a simulated second: advise the drivers in the zones in force."""
        zones = [self.zones[sec.index] for sec, on in zip(self._layout.sections, self._on)
                 if on]
        if self._incident_on and self._incident_zone is not None:
            zones.append(self._incident_zone)
        advised, routes = self._advised, self._routes
        for zone in zones:
            for lane_id, target in zone.lanes:
                for vid in ls.lane.getLastStepVehicleIDs(lane_id):
                    if vid.startswith(BLOCKER_PREFIX):
                        continue
                    route = routes.get(vid)
                    if route is None:
                        route = routes[vid] = frozenset(ls.vehicle.getRoute(vid))
                    if zone.end_edge not in route:
                        continue        # it leaves at an off-ramp first: not its advice
                    if vid not in advised:
                        ls.vehicle.setLaneChangeMode(vid, LC_ADVICE_MODE)
                        advised.add(vid)
                    ls.vehicle.changeLane(vid, target, LC_ADVICE_HOLD_S)
