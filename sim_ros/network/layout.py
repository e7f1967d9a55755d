"""The layout of a built network: the names of the edges, lanes and signals that the seam,
the demand generator and the tests use, and the naming rules behind them.

Lengths are in m, speeds in km/h. See docs/CORRIDOR.md ("Networks") for the geometry.

Naming (reference):

* freeway edges ``fw_entry``, ``fw_up1..n``, and per section ``s{i}_dec`` (deceleration lane,
  ``lanes+1``), ``s{i}_mid`` (or ``s{i}_mid_a``, ``s{i}_inc``, ``s{i}_mid_b`` around the
  incident site), ``s{i}_acc`` (acceleration lane, ``lanes+1``), ``s{i}_down``, then
  ``fw_exit``; ramps ``off{i}``, ``on{i}`` (storage, up to the meter), ``meter{i}`` (meter to
  merge); the meter signal is ``M{i}``.
* intersection ``J{k}``; its approaches by direction of travel D in E, S, W, N:
  ``j{k}_{D}_link`` (2 lanes; 3 for W at an interchange with ``free_right``) then
  ``j{k}_{D}_app`` (4 lanes: right, 2 through, left);
  exits ``j{k}_out_{leg}`` for legs that leave the network, ``x{k}_east`` (ramp terminal to
  the east end) and ``x{k}_west`` (east end to the ramp terminal); ``x{k}_toramp`` (J{k} to
  the ramp terminal R{k}).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
import json

#: Leg (compass side of the intersection) that each approach arrives from.
ARRIVES_FROM = {'E': 'W', 'S': 'N', 'W': 'E', 'N': 'S'}
#: Leg that a vehicle of approach D leaves by for each movement.
LEAVES_BY = {
    'S': {'l': 'E', 't': 'S', 'r': 'W'},
    'N': {'l': 'W', 't': 'N', 'r': 'E'},
    'E': {'l': 'N', 't': 'E', 'r': 'S'},
    'W': {'l': 'S', 't': 'W', 'r': 'N'},
}
#: Approach lanes for each movement (lane 0 is the rightmost).
MOVEMENT_LANES = {'r': (0,), 't': (1, 2), 'l': (3,)}


@dataclass
class SectionLayout:
    """Freeway section ``index`` (1-based) and what is in it. Lengths in m."""

    index: int
    intersection: int               # the intersection beside it (1-based)
    edges: list[str]                # mainline edges, in driving order
    length_m: float
    lanes: int                      # mainline lanes (without auxiliary lanes)
    onramp: str | None = None       # storage edge (cross street to meter)
    onramp_meter_edge: str | None = None
    meter_tls: str | None = None
    offramp: str | None = None
    merge_edge: str | None = None   # acceleration-lane edge
    incident_edge: str | None = None


@dataclass
class IntersectionLayout:
    index: int
    tls: str
    #: Approach edges by direction of travel, upstream (link) first, then the 4-lane part.
    approaches: dict[str, list[str]]
    #: For each SUMO link index of the signal: (approach, movement).
    links: list[tuple[str, str]] = field(default_factory=list)


@dataclass
class Layout:
    name: str
    digest: str
    net_file: str
    freeway_speed_kmh: float = 0.0
    entry_edge: str | None = None
    exit_edge: str | None = None
    upstream_edges: list[str] = field(default_factory=list)
    sections: list[SectionLayout] = field(default_factory=list)
    intersections: list[IntersectionLayout] = field(default_factory=list)
    incident_lane: int | None = None
    incident_section: int | None = None
    # Route building: edge entering each approach from each origin, exits.
    entrances: dict[str, str] = field(default_factory=dict)

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=1)

    @staticmethod
    def from_json(text: str) -> Layout:
        d = json.loads(text)
        d['sections'] = [SectionLayout(**x) for x in d['sections']]
        ints = []
        for x in d['intersections']:
            x['links'] = [tuple(v) for v in x['links']]
            ints.append(IntersectionLayout(**x))
        d['intersections'] = ints
        return Layout(**d)

    def mainline_edges(self) -> list[str]:
        """The freeway's edges from its entry to its exit; none on a network without one."""
        if self.entry_edge is None:
            return []
        edges = [self.entry_edge] + self.upstream_edges
        for s in self.sections:
            edges += s.edges
        return edges + [self.exit_edge]
