"""Lane-change advice as a "lane closed ahead" sign: the LC zones upstream of the on-ramp
merges and of the incident, and the drivers they inform (docs/CORRIDOR.md).

A driver bound through the zone's end who passes its start, d_LC = 800 m upstream of the
merge or incident edge, takes the vehicle class :data:`LC_INFORMED_CLASS`, which the
advised lane of that edge disallows while the advice is in force: for that driver the lane
ends there, so it makes SUMO's strategic lane change early, with the others' cooperation.
Drivers not informed (advice off, or before d_LC) meet the obstacle late. At the incident
the drivers of every lane are informed (the sign); at a merge only the right lane's, and
one still in that lane within :data:`LC_RELEASE_M` of the merge edge is released (advice,
not an order: nobody stops at the end of an open lane).

Units: time s, length m.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..network import Layout
from .programs import BLOCKER_PREFIX

#: Length of the LC-advice zone upstream of a merge or an incident (the paper's d_LC), m.
LC_ZONE_M = 800.0
#: The vehicle class of an informed driver: allowed everywhere but on the advised lane of a
#: zone in force. The shipped vehicles are 'passenger'; an informed driver gets its class
#: back once past the zone, or when the advice ends.
LC_INFORMED_CLASS = 'custom1'
LC_DEFAULT_CLASS = 'passenger'
#: Merge advice only: an informed driver still in the right lane this close to the merge
#: edge, m, is released.
LC_RELEASE_M = 150.0


@dataclass(frozen=True)
class LcZone:
    """An LC-advice zone: the advised lane over LC_ZONE_M upstream of an edge.

    Attributes:
        end_edge: The merge or incident edge the zone leads to.
        lanes: The advised lane on each edge of the zone (lane ids), downstream first; at
            the incident the first is the closed lane of the incident edge itself.
        starts: Per lane of ``lanes``, the position on it (m) from which it lies within
            LC_ZONE_M of the end edge (0: all of it): the zone is cut exactly at d_LC.
        closed_lane: The advised lane on the end edge: the lane an informed driver may
            not use.
        blocked: True at the incident (every lane's drivers are informed, none released).
    """

    end_edge: str
    lanes: tuple[str, ...]
    starts: tuple[float, ...]
    closed_lane: str
    blocked: bool = False

    @property
    def edges(self) -> frozenset[str]:
        return frozenset(lane.rsplit('_', 1)[0] for lane in self.lanes)


class LcAdvice:
    """The advice switched on per section (its merge zone) and at the incident, given once a
    simulated second to the drivers in the zones who pass the zone's end."""

    def __init__(self, layout: Layout, lanes: dict[str, int]):
        self._layout = layout
        self._lanes = lanes
        self._n = layout.sections[0].lanes if layout.sections else 1
        self._on = [False] * len(layout.sections)
        #: section index -> the zone upstream of its merge (set at start)
        self.zones: dict[int, LcZone] = {}
        self._incident_on = False
        #: the incident's zone while the incident is on, else None
        self.incident_zone: LcZone | None = None
        #: zone key (section index or 'incident') -> the drivers it informed and holds
        self.informed: dict[object, set[str]] = {}
        #: zones whose advised lane is closed to informed drivers now
        self._restricted: dict[object, LcZone] = {}
        #: the edges of the route of each vehicle met in a zone, until it arrives
        self._routes: dict[str, frozenset[str]] = {}

    def start(self, ls) -> None:
        """Build the merge zones (needs the lane lengths)."""
        self.zones = {sec.index: self._zone(ls, sec.merge_edge, lane=0)
                      for sec in self._layout.sections if sec.merge_edge}

    def set_section(self, pos: int, on: bool) -> None:
        """Advice at the merge of section ``pos`` (0-based) on or off."""
        self._on[pos] = on

    def set_incident(self, on: bool) -> None:
        """Advice at the incident on or off (in force while the incident is on)."""
        self._incident_on = on

    def open_incident_zone(self, ls, edge: str, lane: int) -> None:
        """The incident started on ``lane`` of ``edge``: its zone includes that edge."""
        self.incident_zone = self._zone(ls, edge, lane=lane, include=True, blocked=True)

    def close_incident_zone(self) -> None:
        self.incident_zone = None

    def forget(self, vid: str) -> None:
        """An arrived vehicle."""
        self._routes.pop(vid, None)
        for held in self.informed.values():
            held.discard(vid)

    def _zone(self, ls, edge: str, lane: int, include: bool = False,
              blocked: bool = False) -> LcZone:
        """The zone of mainline ``lane`` within LC_ZONE_M upstream of ``edge`` (and on it
        with ``include``). On edges with an auxiliary lane on the right (deceleration and
        acceleration lanes) the same mainline lane has index + 1."""
        main = self._layout.mainline_edges()
        idx = main.index(edge)
        lanes, starts, total = [], [], 0.0
        if include:
            lanes.append(f'{edge}_{lane + self._lanes[edge] - self._n}')
            starts.append(0.0)
        j = idx - 1
        while j >= 0 and total < LC_ZONE_M:
            e = main[j]
            k = lane + self._lanes[e] - self._n
            length = ls.lane.getLength(f'{e}_{max(k, 0)}')
            if k >= 0:      # (k < 0: the lane has ended on this edge, a lane drop)
                lanes.append(f'{e}_{k}')
                starts.append(max(0.0, length - (LC_ZONE_M - total)))
            total += length
            j -= 1
        return LcZone(edge, tuple(lanes), tuple(starts),
                      f'{edge}_{lane + self._lanes[edge] - self._n}', blocked)

    def on_step(self, ls) -> None:
        """Once a simulated second: close each zone in force to informed drivers, inform the
        drivers past its start, release those past it; end the zones no longer in force."""
        zones: dict[object, LcZone] = {sec.index: self.zones[sec.index]
                                       for sec, on in zip(self._layout.sections, self._on)
                                       if on and sec.index in self.zones}
        if self._incident_on and self.incident_zone is not None:
            zones['incident'] = self.incident_zone
        for key in [k for k in self._restricted if k not in zones]:
            self._end_zone(ls, key)
        for key, zone in zones.items():
            self._inform(ls, key, zone)

    def _inform(self, ls, key, zone: LcZone) -> None:
        held = self.informed.setdefault(key, set())
        if key not in self._restricted:
            banned = list(ls.lane.getDisallowed(zone.closed_lane))
            if LC_INFORMED_CLASS not in banned:
                ls.lane.setDisallowed(zone.closed_lane, banned + [LC_INFORMED_CLASS])
            self._restricted[key] = zone
        # the right lane's last stretch before a merge, where an informed driver is released
        last_lane = zone.lanes[0] if not zone.blocked else None
        for lane_id, start in zip(zone.lanes, zone.starts):
            if lane_id == zone.closed_lane:
                continue
            if zone.blocked:   # the sign: every mainline lane of the edge
                e = lane_id.rsplit('_', 1)[0]
                k = self._lanes[e]
                vids = [v for ln in range(k - self._n, k)
                        for v in ls.lane.getLastStepVehicleIDs(f'{e}_{ln}')]
            else:
                vids = ls.lane.getLastStepVehicleIDs(lane_id)
            for vid in vids:
                if vid in held or vid.startswith(BLOCKER_PREFIX):
                    continue
                near_end = lane_id == last_lane
                pos = ls.vehicle.getLanePosition(vid) if start > 0 or near_end else 0.0
                if pos < start or (near_end and ls.vehicle.getLaneID(vid) == last_lane
                                   and pos > ls.lane.getLength(lane_id) - LC_RELEASE_M):
                    continue
                route = self._routes.get(vid)
                if route is None:
                    route = self._routes[vid] = frozenset(ls.vehicle.getRoute(vid))
                if zone.end_edge not in route:
                    continue        # it leaves at an off-ramp first: not its advice
                self._set_class(ls, vid, LC_INFORMED_CLASS)
                held.add(vid)
        edges = zone.edges | {zone.end_edge}
        for vid in list(held):
            road = ls.vehicle.getRoadID(vid)
            if road.startswith(':'):
                continue
            gone = road not in edges
            if not gone and last_lane is not None and ls.vehicle.getLaneID(vid) == last_lane:
                gone = ls.vehicle.getLanePosition(vid) > ls.lane.getLength(last_lane) \
                    - LC_RELEASE_M
            if gone:
                held.discard(vid)
                if not any(vid in h for h in self.informed.values()):
                    self._set_class(ls, vid, LC_DEFAULT_CLASS)

    def _end_zone(self, ls, key) -> None:
        zone = self._restricted.pop(key)
        banned = list(ls.lane.getDisallowed(zone.closed_lane))
        if LC_INFORMED_CLASS in banned:
            ls.lane.setDisallowed(zone.closed_lane,
                                  [c for c in banned if c != LC_INFORMED_CLASS])
        for vid in self.informed.pop(key, set()):
            if not any(vid in h for h in self.informed.values()):
                self._set_class(ls, vid, LC_DEFAULT_CLASS)

    @staticmethod
    def _set_class(ls, vid: str, vclass: str) -> None:
        ls.vehicle.setVehicleClass(vid, vclass)
        ls.vehicle.updateBestLanes(vid)   # its lane preferences now, not at the next edge
