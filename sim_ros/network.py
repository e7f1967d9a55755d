"""Generate the SUMO networks from ``config/networks.yaml`` (plain XML -> netconvert).

Three networks come from one generator: the corridor (6 freeway sections beside 7 signalised
intersections), the single-section training network and the isolated calibration
intersection. Built networks are cached under a folder named by a hash of their description
(and of the netconvert version), built in a temporary folder and moved into place only when
complete, so a failed build leaves nothing half-written.

Naming (used by the seam, the demand generator and the tests):

* freeway edges ``fw_entry``, ``fw_up1..n``, and per section ``s{i}_dec`` (deceleration lane,
  ``lanes+1``), ``s{i}_mid`` (or ``s{i}_mid_a``, ``s{i}_inc``, ``s{i}_mid_b`` around the
  incident site), ``s{i}_acc`` (acceleration lane, ``lanes+1``), ``s{i}_down``, then
  ``fw_exit``; ramps ``off{i}``, ``on{i}`` (storage, up to the meter), ``meter{i}`` (meter to
  merge); the meter signal is ``M{i}``.
* intersection ``J{k}``; its approaches by direction of travel D in E, S, W, N:
  ``j{k}_{D}_link`` (2 lanes) then ``j{k}_{D}_app`` (4 lanes: right, 2 through, left);
  exits ``j{k}_out_{leg}`` for legs that leave the network, ``x{k}_east`` (ramp terminal to
  the east end) and ``x{k}_west`` (east end to the ramp terminal); ``x{k}_toramp`` (J{k} to
  the ramp terminal R{k}).
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

from arterial_ros.planner import APPROACHES, MOVEMENTS

from .config import ConfigError, Section, config_path, load_yaml

KMH = 1.0 / 3.6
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


class NetworkBuildError(RuntimeError):
    """netconvert is missing or failed."""


@dataclass(frozen=True)
class FreewaySpec:
    lanes: int
    speed_limit_kmh: float
    entry_m: float
    upstream_zone_m: float
    upstream_zone_edges: int
    exit_m: float
    length_factor: float
    deceleration_lane_m: float
    diverge_to_merge_m: float
    acceleration_lane_m: float
    offramp_m: float
    onramp_storage_m: float
    onramp_meter_to_merge_m: float
    ramp_speed_kmh: float


@dataclass(frozen=True)
class ArterialSpec:
    speed_limit_kmh: float
    link_lanes: int
    approach_lanes: int
    approach_m: float
    cross_street_m: float
    ramp_terminal_m: float


@dataclass(frozen=True)
class SectionSpec:
    onramp: bool
    offramp: bool


@dataclass(frozen=True)
class IncidentSite:
    section: int          # 1-based
    lane: int             # 0 = rightmost
    offset_after_diverge_m: float
    length_m: float


@dataclass(frozen=True)
class NetworkSpec:
    name: str
    arterial: ArterialSpec
    freeway: FreewaySpec | None
    spacing_m: tuple[float, ...]
    sections: tuple[SectionSpec, ...]
    incident: IncidentSite | None
    section_lengths_m: tuple[float, ...] | None = None

    @property
    def n_intersections(self) -> int:
        return len(self.spacing_m) + 1

    def section_length_m(self, i: int) -> float:
        """Length of freeway section ``i`` (1-based), m."""
        if self.section_lengths_m is not None:
            return self.section_lengths_m[i - 1]
        assert self.freeway is not None
        return self.spacing_m[i - 1] * self.freeway.length_factor

    def digest(self) -> str:
        text = json.dumps(asdict(self), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------------------------------
# Reading the spec
# ---------------------------------------------------------------------------------------
_FREEWAY_KEYS = set(FreewaySpec.__dataclass_fields__)
_ARTERIAL_KEYS = set(ArterialSpec.__dataclass_fields__)


def _read_freeway(s: Section) -> FreewaySpec:
    s.reject_unknown(_FREEWAY_KEYS)
    return FreewaySpec(
        lanes=s.integer('lanes', min=1, max=8),
        speed_limit_kmh=s.number('speed_limit_kmh', min=20, max=200),
        entry_m=s.number('entry_m', min=100),
        upstream_zone_m=s.number('upstream_zone_m', min=100),
        upstream_zone_edges=s.integer('upstream_zone_edges', min=1, max=20),
        exit_m=s.number('exit_m', min=100),
        length_factor=s.number('length_factor', min=0.5, max=2.0),
        deceleration_lane_m=s.number('deceleration_lane_m', min=50),
        diverge_to_merge_m=s.number('diverge_to_merge_m', min=100),
        acceleration_lane_m=s.number('acceleration_lane_m', min=50),
        offramp_m=s.number('offramp_m', min=50),
        onramp_storage_m=s.number('onramp_storage_m', min=300),
        onramp_meter_to_merge_m=s.number('onramp_meter_to_merge_m', min=20),
        ramp_speed_kmh=s.number('ramp_speed_kmh', min=10, max=120),
    )


def _read_arterial(s: Section) -> ArterialSpec:
    s.reject_unknown(_ARTERIAL_KEYS)
    spec = ArterialSpec(
        speed_limit_kmh=s.number('speed_limit_kmh', min=10, max=120),
        link_lanes=s.integer('link_lanes', min=2, max=2),
        approach_lanes=s.integer('approach_lanes', min=4, max=4),
        approach_m=s.number('approach_m', min=100),
        cross_street_m=s.number('cross_street_m', min=200),
        ramp_terminal_m=s.number('ramp_terminal_m', min=150),
    )
    if spec.ramp_terminal_m <= spec.approach_m + 20:
        raise s.error('must exceed approach_m by more than 20 m', 'ramp_terminal_m')
    return spec


def load_network_spec(name: str, path: str | Path | None = None) -> NetworkSpec:
    """Read network ``name`` from ``networks.yaml``; errors name the file and key."""
    path = Path(path) if path is not None else config_path('networks.yaml')
    top = load_yaml(path)
    nets = top.section('networks')
    if name not in nets:
        raise nets.error(f'unknown network {name!r}; known: {", ".join(nets.keys())}')
    s = nets.section(name)
    s.reject_unknown({'description', 'freeway', 'arterial', 'intersection_spacing_m',
                      'sections', 'incident', 'section_lengths_m'})
    arterial = _read_arterial(s.section('arterial'))
    sections = tuple(SectionSpec(onramp=x.boolean('onramp'), offramp=x.boolean('offramp'))
                     for x in s.sections('sections'))
    freeway = _read_freeway(s.section('freeway')) if sections else None
    spacing = tuple(s.numbers('intersection_spacing_m', min=500))
    lengths = None
    if 'section_lengths_m' in s:
        lengths = tuple(s.numbers('section_lengths_m', length=len(sections), min=500))
    n_int = len(spacing) + 1
    if sections and len(sections) > n_int:
        raise s.error(f'{len(sections)} sections need at least {len(sections)} intersections '
                      f'(got {n_int})', 'sections')
    if sections and lengths is None and len(spacing) < len(sections):
        raise s.error('give section_lengths_m when the last section has no intersection '
                      'after it', 'intersection_spacing_m')
    incident = None
    if 'incident' in s:
        x = s.section('incident')
        x.reject_unknown(set(IncidentSite.__dataclass_fields__))
        incident = IncidentSite(
            section=x.integer('section', min=1, max=max(1, len(sections))),
            lane=x.integer('lane', min=0, max=(freeway.lanes - 1) if freeway else 0),
            offset_after_diverge_m=x.number('offset_after_diverge_m', min=10),
            length_m=x.number('length_m', min=10, max=500))
        if freeway and (incident.offset_after_diverge_m + incident.length_m
                        > freeway.diverge_to_merge_m - 20):
            raise x.error('the incident stretch must end 20 m before the on-ramp merge',
                          'offset_after_diverge_m')
    spec = NetworkSpec(name=name, arterial=arterial, freeway=freeway, spacing_m=spacing,
                       sections=sections, incident=incident, section_lengths_m=lengths)
    if freeway:
        for i in range(1, len(sections) + 1):
            need = (freeway.deceleration_lane_m + freeway.diverge_to_merge_m
                    + freeway.acceleration_lane_m + 100)
            if spec.section_length_m(i) < need:
                key = 'section_lengths_m' if lengths is not None else 'intersection_spacing_m'
                raise s.error(f'section {i} is {spec.section_length_m(i):.0f} m long, shorter '
                              f'than its interchange ({need:.0f} m)', key)
    return spec


# ---------------------------------------------------------------------------------------
# Layout: what the seam needs to know about a built network
# ---------------------------------------------------------------------------------------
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
    def from_json(text: str) -> 'Layout':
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


# ---------------------------------------------------------------------------------------
# XML generation
# ---------------------------------------------------------------------------------------
class _Xml:
    def __init__(self):
        self.nodes: list[str] = []
        self.edges: list[str] = []
        self.cons: list[str] = []
        self._node_ids: set[str] = set()

    def node(self, nid: str, x: float, y: float, kind: str = 'priority') -> str:
        if nid not in self._node_ids:
            self._node_ids.add(nid)
            self.nodes.append(f'  <node id="{nid}" x="{x:.2f}" y="{y:.2f}" type="{kind}"/>')
        return nid

    def edge(self, eid: str, frm: str, to: str, lanes: int, speed_kmh: float,
             length: float | None = None, priority: int = 1) -> str:
        attrs = (f'id="{eid}" from="{frm}" to="{to}" numLanes="{lanes}" '
                 f'speed="{speed_kmh * KMH:.3f}" priority="{priority}"')
        if length is not None:
            attrs += f' length="{length:.2f}"'
        self.edges.append(f'  <edge {attrs}/>')
        return eid

    def con(self, frm: str, to: str, from_lane: int, to_lane: int) -> None:
        self.cons.append(f'  <connection from="{frm}" to="{to}" fromLane="{from_lane}" '
                         f'toLane="{to_lane}"/>')

    def write(self, folder: Path) -> tuple[Path, Path, Path]:
        n, e, c = folder / 'net.nod.xml', folder / 'net.edg.xml', folder / 'net.con.xml'
        n.write_text('<nodes>\n' + '\n'.join(self.nodes) + '\n</nodes>\n')
        e.write_text('<edges>\n' + '\n'.join(self.edges) + '\n</edges>\n')
        c.write_text('<connections>\n' + '\n'.join(self.cons) + '\n</connections>\n')
        return n, e, c


def _connect_widening(x: _Xml, frm: str, to: str, n_from: int, extra_right: bool) -> None:
    """Connect ``n_from`` lanes to ``n_from + 1`` lanes (an auxiliary lane on the right)."""
    for lane in range(n_from):
        x.con(frm, to, lane, lane + 1)
    if extra_right:
        x.con(frm, to, 0, 0)


def _generate(spec: NetworkSpec, net_file: str) -> tuple[_Xml, Layout]:
    """Describe the network as nodes, edges and connections, plus the seam's layout."""
    x = _Xml()
    art = spec.arterial
    K = spec.n_intersections
    layout = Layout(name=spec.name, digest=spec.digest(), net_file=net_file)
    ys = [0.0]
    for d in spec.spacing_m:
        ys.append(ys[-1] - d)
    has_ramps = {i + 1 for i in range(len(spec.sections))}
    ramp_x = art.ramp_terminal_m           # ramp terminal R{k}, on the east leg
    fw_x = ramp_x + 250.0                  # freeway line, drawn east of the terminals
    app = art.approach_m
    v_art = art.speed_limit_kmh

    # -- intersections and their legs ------------------------------------------------------
    for k in range(1, K + 1):
        y = ys[k - 1]
        j = x.node(f'J{k}', 0.0, y, 'traffic_light')
        approaches: dict[str, list[str]] = {}
        # approach "stub" nodes, 100 m before the stop line, one per arriving leg
        stub = {'N': (0.0, y + app), 'S': (0.0, y - app), 'W': (-app, y), 'E': (app, y)}
        # far ends of the legs
        north = f'J{k - 1}' if k > 1 else x.node('Nend', 0.0, y + art.cross_street_m)
        south = f'J{k + 1}' if k < K else None
        if south is None:
            south = x.node('Send', 0.0, y - art.cross_street_m)
        west = x.node(f'W{k}', -art.cross_street_m, y)
        east = (x.node(f'R{k}', ramp_x, y) if k in has_ramps
                else x.node(f'E{k}', art.cross_street_m, y))
        ends = {'N': north, 'S': south, 'W': west, 'E': east}
        leg_len = {'N': (spec.spacing_m[k - 2] if k > 1 else art.cross_street_m),
                   'S': (spec.spacing_m[k - 1] if k < K else art.cross_street_m),
                   'W': art.cross_street_m,
                   'E': art.ramp_terminal_m if k in has_ramps else art.cross_street_m}
        for d in APPROACHES:
            leg = ARRIVES_FROM[d]
            a = x.node(f'A{k}{d}', *stub[leg])
            link = x.edge(f'j{k}_{d}_link', ends[leg], a, art.link_lanes, v_art,
                          length=leg_len[leg] - app, priority=2)
            ap = x.edge(f'j{k}_{d}_app', a, j, art.approach_lanes, v_art, length=app)
            x.con(link, ap, 0, 0)
            x.con(link, ap, 0, 1)
            x.con(link, ap, 1, 2)
            x.con(link, ap, 1, 3)
            approaches[d] = [link, ap]
        # departures: to a neighbour's approach link, or an exit edge
        out_edge = {}
        for leg in ('N', 'S', 'W', 'E'):
            if leg == 'N' and k > 1:
                out_edge[leg] = f'j{k - 1}_N_link'
            elif leg == 'S' and k < K:
                out_edge[leg] = f'j{k + 1}_S_link'
            elif leg == 'E' and k in has_ramps:
                out_edge[leg] = x.edge(f'x{k}_toramp', j, east, art.link_lanes, v_art,
                                       length=art.ramp_terminal_m, priority=2)
            else:
                out_edge[leg] = x.edge(f'j{k}_out_{leg}', j, ends[leg], art.link_lanes,
                                       v_art, length=leg_len[leg])
        layout.intersections.append(IntersectionLayout(index=k, tls=j,
                                                       approaches=approaches))
        for d in APPROACHES:
            for m in MOVEMENTS:
                to = out_edge[LEAVES_BY[d][m]]
                targets = (0,) if m == 'r' else ((0, 1) if m == 't' else (1,))
                for lane, tl in zip(MOVEMENT_LANES[m], targets):
                    x.con(f'j{k}_{d}_app', to, lane, tl)
        if k in has_ramps:
            e = x.node(f'E{k}', ramp_x + art.cross_street_m, y)
            x.edge(f'x{k}_east', east, e, art.link_lanes, v_art, length=art.cross_street_m,
                   priority=2)
            x.edge(f'x{k}_west', e, east, art.link_lanes, v_art, length=art.cross_street_m,
                   priority=2)
        # entrances, by approach, for the demand generator
        if k == 1:
            layout.entrances['N_end'] = 'j1_S_link'
        if k == K:
            layout.entrances['S_end'] = f'j{K}_N_link'
        layout.entrances[f'W{k}'] = f'j{k}_E_link'
        layout.entrances[f'E{k}'] = f'x{k}_west' if k in has_ramps else f'j{k}_W_link'

    # -- freeway -------------------------------------------------------------------------
    fw = spec.freeway
    if fw is None:
        return x, layout
    layout.freeway_speed_kmh = fw.speed_limit_kmh
    v = fw.speed_limit_kmh
    n = fw.lanes
    y_top = ys[0] + fw.deceleration_lane_m + fw.diverge_to_merge_m / 2
    y = y_top + fw.upstream_zone_m + fw.entry_m
    prev = x.node('F0', fw_x, y)
    y -= fw.entry_m
    nxt = x.node('U0', fw_x, y)
    layout.entry_edge = x.edge('fw_entry', prev, nxt, n, v, length=fw.entry_m)
    last = layout.entry_edge
    prev = nxt
    step = fw.upstream_zone_m / fw.upstream_zone_edges
    for u in range(1, fw.upstream_zone_edges + 1):
        y -= step
        nxt = x.node(f'U{u}', fw_x, y)
        e = x.edge(f'fw_up{u}', prev, nxt, n, v, length=step)
        for lane in range(n):
            x.con(last, e, lane, lane)
        layout.upstream_edges.append(e)
        last, prev = e, nxt

    def y_next_section(i: int) -> float:
        """Drawn y of the end of section i (the edges carry their true lengths)."""
        if i < len(ys):
            return ys[i] + fw.deceleration_lane_m + fw.diverge_to_merge_m / 2
        return ys[i - 1] - fw.diverge_to_merge_m / 2 - fw.acceleration_lane_m - 300.0

    def chain(eid: str, frm: str, to: str, lanes: int, length: float) -> str:
        nonlocal last
        e = x.edge(eid, frm, to, lanes, v, length=length, priority=3)
        last = e
        return e

    for i, sec in enumerate(spec.sections, start=1):
        yk = ys[i - 1]
        L = spec.section_length_m(i)
        slay = SectionLayout(index=i, intersection=i, edges=[], length_m=L, lanes=n)
        y_div = yk + fw.diverge_to_merge_m / 2
        y_mrg = yk - fw.diverge_to_merge_m / 2
        # deceleration lane and diverge
        d_node = x.node(f'D{i}', fw_x, y_div)
        prev_last = last
        dec = chain(f's{i}_dec', prev, d_node, n + (1 if sec.offramp else 0),
                    fw.deceleration_lane_m)
        if sec.offramp:
            _connect_widening(x, prev_last, dec, n, extra_right=True)
            slay.offramp = x.edge(f'off{i}', d_node, f'R{i}', 1, fw.ramp_speed_kmh,
                                  length=fw.offramp_m)
            x.con(dec, slay.offramp, 0, 0)
            # off-ramp joins the westbound cross street towards the intersection
            x.con(slay.offramp, f'j{i}_W_link', 0, 0)
            x.con(slay.offramp, f'x{i}_east', 0, 0)
        else:
            for lane in range(n):
                x.con(prev_last, dec, lane, lane)
        slay.edges.append(dec)
        # mainline between the ramps (with the incident site split out)
        inc = spec.incident if (spec.incident and spec.incident.section == i) else None
        off = 1 if sec.offramp else 0
        g_node = x.node(f'G{i}', fw_x, y_mrg)
        pieces: list[tuple[str, float]]
        if inc:
            rest = fw.diverge_to_merge_m - inc.offset_after_diverge_m - inc.length_m
            pieces = [(f's{i}_mid_a', inc.offset_after_diverge_m), (f's{i}_inc', inc.length_m),
                      (f's{i}_mid_b', rest)]
        else:
            pieces = [(f's{i}_mid', fw.diverge_to_merge_m)]
        frm, yy = d_node, y_div
        first = True
        for eid, length in pieces:
            yy -= length
            to = g_node if eid == pieces[-1][0] else x.node(f'P{eid}', fw_x, yy)
            src = last
            e = chain(eid, frm, to, n, length)
            for lane in range(n):
                x.con(src, e, lane + (off if first else 0), lane)
            first = False
            slay.edges.append(e)
            frm = to
        if inc:
            slay.incident_edge = f's{i}_inc'
            layout.incident_lane = inc.lane
            layout.incident_section = i
        # on-ramp, merge and acceleration lane
        a_node = x.node(f'Acc{i}', fw_x, y_mrg - fw.acceleration_lane_m)
        mid_last = last
        if sec.onramp:
            m_node = x.node(f'M{i}', fw_x - 60.0, y_mrg + 40.0, 'traffic_light')
            slay.onramp = x.edge(f'on{i}', f'R{i}', m_node, 1, fw.ramp_speed_kmh,
                                 length=fw.onramp_storage_m)
            slay.onramp_meter_edge = x.edge(f'meter{i}', m_node, g_node, 1,
                                            fw.ramp_speed_kmh,
                                            length=fw.onramp_meter_to_merge_m)
            slay.meter_tls = m_node
            x.con(slay.onramp, slay.onramp_meter_edge, 0, 0)
            x.con(f'x{i}_toramp', slay.onramp, 0, 0)
            x.con(f'x{i}_west', slay.onramp, 1, 0)
            acc = chain(f's{i}_acc', g_node, a_node, n + 1, fw.acceleration_lane_m)
            _connect_widening(x, mid_last, acc, n, extra_right=False)
            x.con(slay.onramp_meter_edge, acc, 0, 0)
            slay.merge_edge = acc
            slay.edges.append(acc)
            down_len = L - fw.deceleration_lane_m - fw.diverge_to_merge_m \
                - fw.acceleration_lane_m
            s_node = x.node(f'S{i}', fw_x, y_next_section(i))
            src = last
            down = chain(f's{i}_down', a_node, s_node, n, down_len)
            for lane in range(n):  # the acceleration lane (0) ends: a forced merge
                x.con(src, down, lane + 1, lane)
        else:
            down_len = L - fw.deceleration_lane_m - fw.diverge_to_merge_m
            s_node = x.node(f'S{i}', fw_x, y_next_section(i))
            src = last
            down = chain(f's{i}_down', g_node, s_node, n, down_len)
            for lane in range(n):
                x.con(src, down, lane, lane)
        slay.edges.append(down)
        # the cross street's own connections at the ramp terminal
        x.con(f'x{i}_toramp', f'x{i}_east', 0, 0)
        x.con(f'x{i}_toramp', f'x{i}_east', 1, 1)
        x.con(f'x{i}_west', f'j{i}_W_link', 0, 0)
        x.con(f'x{i}_west', f'j{i}_W_link', 1, 1)
        layout.sections.append(slay)
        prev = s_node
    end = x.node('F_end', fw_x, y_next_section(len(spec.sections)) - fw.exit_m)
    src = last
    layout.exit_edge = chain('fw_exit', prev, end, n, fw.exit_m)
    for lane in range(n):
        x.con(src, layout.exit_edge, lane, lane)
    layout.entrances['freeway'] = layout.entry_edge
    return x, layout


# ---------------------------------------------------------------------------------------
# Building and caching
# ---------------------------------------------------------------------------------------
def find_binary(name: str) -> str:
    """Locate a SUMO binary (``sumo``, ``netconvert``): SUMO_HOME/bin, the eclipse-sumo
    wheel, then PATH. Raises :class:`NetworkBuildError` naming what was searched."""
    searched = []
    home = os.environ.get('SUMO_HOME')
    if home:
        cand = Path(home) / 'bin' / name
        searched.append(str(cand))
        if cand.exists():
            return str(cand)
    try:
        import sumo  # the eclipse-sumo wheel
        cand = Path(sumo.SUMO_HOME) / 'bin' / name
        searched.append(str(cand))
        if cand.exists():
            return str(cand)
    except Exception:  # noqa: BLE001 - wheel not installed
        searched.append('python package eclipse-sumo (not importable)')
    found = shutil.which(name)
    if found:
        return found
    searched.append('PATH')
    raise NetworkBuildError(f'SUMO binary {name!r} not found (searched {", ".join(searched)}). '
                            'Install eclipse-sumo (pip) or set SUMO_HOME.')


def _netconvert_version(binary: str) -> str:
    out = subprocess.run([binary, '--version'], capture_output=True, text=True, check=False)
    return out.stdout.splitlines()[0] if out.stdout else 'unknown'


def cache_dir() -> Path:
    """Where built networks are kept: ``$FTC_CACHE_DIR`` or ``~/.cache/ftc_ros``."""
    root = os.environ.get('FTC_CACHE_DIR')
    return Path(root) if root else Path.home() / '.cache' / 'ftc_ros'


@dataclass(frozen=True)
class BuiltNetwork:
    spec: NetworkSpec
    folder: Path
    layout: Layout

    @property
    def net_file(self) -> Path:
        return self.folder / 'net.net.xml'


def build_network(spec: NetworkSpec, *, cache: Path | None = None,
                  force: bool = False) -> BuiltNetwork:
    """Build (or reuse from the cache) the SUMO network for ``spec``."""
    binary = find_binary('netconvert')
    key = hashlib.sha256((spec.digest() + _netconvert_version(binary) + _GENERATOR_VERSION)
                         .encode()).hexdigest()[:16]
    root = (cache or cache_dir()) / 'networks'
    folder = root / f'{spec.name}-{key}'
    if folder.exists() and not force and (folder / 'layout.json').exists():
        layout = Layout.from_json((folder / 'layout.json').read_text())
        return BuiltNetwork(spec, folder, layout)
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f'.{spec.name}-', dir=root))
    try:
        xml, layout = _generate(spec, 'net.net.xml')
        nod, edg, con = xml.write(tmp)
        cmd = [binary, '--node-files', str(nod), '--edge-files', str(edg),
               '--connection-files', str(con), '--output-file', str(tmp / 'net.net.xml'),
               '--no-turnarounds', 'true', '--tls.default-type', 'static',
               '--junctions.corner-detail', '0', '--no-internal-links', 'false',
               '--offset.disable-normalization', 'true', '--tls.yellow.time', '3']
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise NetworkBuildError(f'netconvert failed for network {spec.name!r}:\n'
                                    f'{proc.stderr.strip()[-2000:]}')
        (tmp / 'netconvert.log').write_text(proc.stderr)
        _read_signal_links(tmp / 'net.net.xml', layout)
        (tmp / 'layout.json').write_text(layout.to_json())
        if folder.exists():
            shutil.rmtree(folder)
        os.replace(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return BuiltNetwork(spec, folder, layout)


def _read_signal_links(net_file: Path, layout: Layout) -> None:
    """Fill each intersection's link-index -> (approach, movement) table from the net."""
    import xml.etree.ElementTree as ET
    root = ET.parse(net_file).getroot()
    by_tls: dict[str, dict[int, tuple[str, str]]] = {}
    for c in root.iter('connection'):
        tl = c.get('tl')
        if not tl or not tl.startswith('J'):
            continue
        frm = c.get('from')  # j{k}_{D}_app
        parts = frm.split('_')
        d = parts[1]
        lane = int(c.get('fromLane'))
        m = next(mv for mv, lanes in MOVEMENT_LANES.items() if lane in lanes)
        by_tls.setdefault(tl, {})[int(c.get('linkIndex'))] = (d, m)
    for inter in layout.intersections:
        table = by_tls.get(inter.tls, {})
        inter.links = [table[i] for i in range(len(table))]


#: Bump when the generator changes what it writes, so cached networks are rebuilt.
_GENERATOR_VERSION = 'gen-1'


def load_network(name: str, *, path: str | Path | None = None,
                 cache: Path | None = None) -> BuiltNetwork:
    """Read the spec of network ``name`` and build it (cached)."""
    return build_network(load_network_spec(name, path), cache=cache)


__all__ = ['APPROACHES', 'MOVEMENTS', 'LEAVES_BY', 'ARRIVES_FROM', 'BuiltNetwork', 'ConfigError',
           'Layout', 'NetworkBuildError', 'NetworkSpec', 'build_network', 'find_binary',
           'load_network', 'load_network_spec']
