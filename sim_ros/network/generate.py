"""Plain-XML generation: a :class:`NetworkSpec` as SUMO nodes, edges and connections.

Three networks come from one generator: the corridor (6 freeway sections beside 7 signalised
intersections), the single-section training network and the isolated calibration
intersection. The arterial runs north-south along x = 0 m, intersection 1 at y = 0 m and the
others south of it; the freeway is drawn as a straight line east of the ramp terminals, and
every edge carries its true length. Lengths and coordinates are in m, speeds in km/h (written
to the XML in m/s). The names follow :mod:`sim_ros.network.layout`; see docs/CORRIDOR.md
("Networks") for the geometry.
"""
from __future__ import annotations

from pathlib import Path

from ftc_contracts.signals import APPROACHES, MOVEMENTS

from .layout import (ARRIVES_FROM, LEAVES_BY, MOVEMENT_LANES, IntersectionLayout, Layout,
                     SectionLayout)
from .spec import ArterialSpec, FreewaySpec, IncidentSite, NetworkSpec

#: m/s per km/h: ``speed_kmh * KMH`` is SUMO's speed, m/s.
KMH = 1.0 / 3.6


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
    """Describe the network as nodes, edges and connections, plus the seam's layout.

    The intersections first (north to south, ``spec.spacing_m`` m apart), then the freeway
    from its entry to its exit; every intersection beside a freeway section has a ramp
    terminal on its east leg. Coordinates in m; ``net_file`` is only recorded in the layout.
    """
    x = _Xml()
    layout = Layout(name=spec.name, digest=spec.digest(), net_file=net_file)
    ys = [0.0]                              # drawn y of each intersection, m
    for d in spec.spacing_m:
        ys.append(ys[-1] - d)
    terminals = {i + 1 for i in range(len(spec.sections))}
    for k, y in enumerate(ys, start=1):
        _intersection(x, spec, layout, k, y, terminal=k in terminals,
                      added_lane=k in terminals and free_right(spec, k))
    fw = spec.freeway
    if fw is None:
        return x, layout
    layout.freeway_speed_kmh = fw.speed_limit_kmh
    fw_x = spec.arterial.ramp_terminal_m + 250.0   # drawn east of the ramp terminals, m
    y_top = ys[0] + fw.deceleration_lane_m + fw.diverge_to_merge_m / 2
    prev, last = _freeway_upstream(x, fw, layout, fw_x, y_top)
    for i in range(1, len(spec.sections) + 1):
        prev, last = _freeway_section(x, spec, layout, ys, fw_x, i, prev, last)
        _ramp_terminal_connections(x, i, shift=1 if free_right(spec, i) else 0)
    _freeway_exit(x, fw, layout, fw_x, _section_end_y(fw, ys, len(spec.sections)), prev, last)
    return x, layout


def free_right(spec: NetworkSpec, k: int) -> bool:
    """Whether the off-ramp of section ``k`` ends in a free right turn into its own added
    lane of the westbound cross street (``offramp_terminal: free_right``)."""
    fw = spec.freeway
    return (fw is not None and fw.offramp_terminal == 'free_right'
            and k <= len(spec.sections) and spec.sections[k - 1].offramp)


# ---------------------------------------------------------------------------------------
# The arterial: intersections, their legs, the cross streets at the ramp terminals
# ---------------------------------------------------------------------------------------
def _intersection(x: _Xml, spec: NetworkSpec, layout: Layout, k: int, y: float,
                  terminal: bool, added_lane: bool = False) -> None:
    """Signalised intersection ``J{k}``, drawn at (0, ``y``) m, with its four legs.

    The north and south legs run to the neighbouring intersections (``spec.spacing_m``, m) or
    ``arterial.cross_street_m`` m to the network's ends, the west leg ``cross_street_m`` m;
    the east leg runs ``arterial.ramp_terminal_m`` m to the ramp terminal ``R{k}`` when
    ``terminal`` (the cross street then goes on east of it), else ``cross_street_m`` m. All
    at the arterial speed limit (km/h). With ``added_lane`` the westbound link has a third
    lane, the off-ramp's. Adds the intersection and its entrances to ``layout``.
    """
    art = spec.arterial
    K = spec.n_intersections
    j = x.node(f'J{k}', 0.0, y, 'traffic_light')
    # far ends of the legs
    north = f'J{k - 1}' if k > 1 else x.node('Nend', 0.0, y + art.cross_street_m)
    south = f'J{k + 1}' if k < K else None
    if south is None:
        south = x.node('Send', 0.0, y - art.cross_street_m)
    west = x.node(f'W{k}', -art.cross_street_m, y)
    east = (x.node(f'R{k}', art.ramp_terminal_m, y) if terminal
            else x.node(f'E{k}', art.cross_street_m, y))
    ends = {'N': north, 'S': south, 'W': west, 'E': east}
    leg_len = {'N': (spec.spacing_m[k - 2] if k > 1 else art.cross_street_m),
               'S': (spec.spacing_m[k - 1] if k < K else art.cross_street_m),
               'W': art.cross_street_m,
               'E': art.ramp_terminal_m if terminal else art.cross_street_m}
    approaches = _arrivals(x, art, k, y, j, ends, leg_len, added_lane)
    out_edge = _departures(x, art, k, K, j, ends, leg_len, terminal)
    layout.intersections.append(IntersectionLayout(index=k, tls=j, approaches=approaches))
    for d in APPROACHES:
        for m in MOVEMENTS:
            to = out_edge[LEAVES_BY[d][m]]
            targets = (0,) if m == 'r' else ((0, 1) if m == 't' else (1,))
            for lane, tl in zip(MOVEMENT_LANES[m], targets):
                x.con(f'j{k}_{d}_app', to, lane, tl)
    if terminal:
        _cross_street_east(x, art, k, y, east)
    # entrances, by approach, for the demand generator
    if k == 1:
        layout.entrances['N_end'] = 'j1_S_link'
    if k == K:
        layout.entrances['S_end'] = f'j{K}_N_link'
    layout.entrances[f'W{k}'] = f'j{k}_E_link'
    layout.entrances[f'E{k}'] = f'x{k}_west' if terminal else f'j{k}_W_link'


def _arrivals(x: _Xml, art: ArterialSpec, k: int, y: float, j: str, ends: dict[str, str],
              leg_len: dict[str, float], added_lane: bool = False) -> dict[str, list[str]]:
    """The four approaches of ``J{k}`` (drawn at y, m), by direction of travel.

    Each is a 2-lane link of ``leg_len - approach_m`` m from the far end of its leg, then the
    4-lane approach (right, 2 through, left) over the last ``arterial.approach_m`` m, at the
    arterial speed limit (km/h). With ``added_lane`` the westbound link has 3 lanes: lane 0
    (the off-ramp's) feeds approach lanes 0-1, lane 1 lanes 1-2, lane 2 lanes 2-3. Returns
    the link and approach edges of each.
    """
    app = art.approach_m
    v_art = art.speed_limit_kmh
    # approach "stub" nodes, approach_m before the stop line, one per arriving leg
    stub = {'N': (0.0, y + app), 'S': (0.0, y - app), 'W': (-app, y), 'E': (app, y)}
    approaches: dict[str, list[str]] = {}
    for d in APPROACHES:
        leg = ARRIVES_FROM[d]
        a = x.node(f'A{k}{d}', *stub[leg])
        extra = added_lane and d == 'W'
        link = x.edge(f'j{k}_{d}_link', ends[leg], a, art.link_lanes + extra, v_art,
                      length=leg_len[leg] - app, priority=2)
        ap = x.edge(f'j{k}_{d}_app', a, j, art.approach_lanes, v_art, length=app)
        feeds = (((0, 0), (0, 1), (1, 1), (1, 2), (2, 2), (2, 3)) if extra
                 else ((0, 0), (0, 1), (1, 2), (1, 3)))
        for lane, to_lane in feeds:
            x.con(link, ap, lane, to_lane)
        approaches[d] = [link, ap]
    return approaches


def _departures(x: _Xml, art: ArterialSpec, k: int, K: int, j: str, ends: dict[str, str],
                leg_len: dict[str, float], terminal: bool) -> dict[str, str]:
    """The edge leaving ``J{k}`` by each leg (of the ``K`` intersections).

    A neighbour's approach link, the 2-lane ``x{k}_toramp`` (``arterial.ramp_terminal_m`` m)
    to the ramp terminal when ``terminal``, or a 2-lane exit ``j{k}_out_{leg}`` of the leg's
    length (m) out of the network; at the arterial speed limit (km/h).
    """
    v_art = art.speed_limit_kmh
    out_edge = {}
    for leg in ('N', 'S', 'W', 'E'):
        if leg == 'N' and k > 1:
            out_edge[leg] = f'j{k - 1}_N_link'
        elif leg == 'S' and k < K:
            out_edge[leg] = f'j{k + 1}_S_link'
        elif leg == 'E' and terminal:
            out_edge[leg] = x.edge(f'x{k}_toramp', j, ends['E'], art.link_lanes, v_art,
                                   length=art.ramp_terminal_m, priority=2)
        else:
            out_edge[leg] = x.edge(f'j{k}_out_{leg}', j, ends[leg], art.link_lanes,
                                   v_art, length=leg_len[leg])
    return out_edge


def _cross_street_east(x: _Xml, art: ArterialSpec, k: int, y: float, terminal: str) -> None:
    """The cross street east of ramp terminal ``R{k}`` (drawn at y, m): ``x{k}_east`` out to
    the east end ``E{k}`` and ``x{k}_west`` back, 2 lanes of ``arterial.cross_street_m`` m
    each at the arterial speed limit (km/h)."""
    v_art = art.speed_limit_kmh
    e = x.node(f'E{k}', art.ramp_terminal_m + art.cross_street_m, y)
    x.edge(f'x{k}_east', terminal, e, art.link_lanes, v_art, length=art.cross_street_m,
           priority=2)
    x.edge(f'x{k}_west', e, terminal, art.link_lanes, v_art, length=art.cross_street_m,
           priority=2)


def _ramp_terminal_connections(x: _Xml, k: int, shift: int = 0) -> None:
    """The cross street's own lane connections through ramp terminal ``R{k}`` (2 lanes each
    way, lane to lane; no lengths or speeds here); westbound into the link's lanes
    ``shift`` and up (1 when its lane 0 is the off-ramp's added lane). The ramps'
    connections to the cross street are made with the freeway section."""
    x.con(f'x{k}_toramp', f'x{k}_east', 0, 0)
    x.con(f'x{k}_toramp', f'x{k}_east', 1, 1)
    x.con(f'x{k}_west', f'j{k}_W_link', 0, 0 + shift)
    x.con(f'x{k}_west', f'j{k}_W_link', 1, 1 + shift)


# ---------------------------------------------------------------------------------------
# The freeway: entry and upstream zone, sections with their ramps, exit
# ---------------------------------------------------------------------------------------
def _mainline(x: _Xml, fw: FreewaySpec, eid: str, frm: str, to: str, lanes: int,
              length: float) -> str:
    """A freeway edge of a section or of the exit: ``length`` m at the freeway speed limit
    (km/h), priority 3."""
    return x.edge(eid, frm, to, lanes, fw.speed_limit_kmh, length=length, priority=3)


def _section_end_y(fw: FreewaySpec, ys: list[float], i: int) -> float:
    """Drawn y (m) of the end of section i (the edges carry their true lengths)."""
    if i < len(ys):
        return ys[i] + fw.deceleration_lane_m + fw.diverge_to_merge_m / 2
    return ys[i - 1] - fw.diverge_to_merge_m / 2 - fw.acceleration_lane_m - 300.0


def _freeway_upstream(x: _Xml, fw: FreewaySpec, layout: Layout, fw_x: float,
                      y_top: float) -> tuple[str, str]:
    """The freeway's entry edge (``fw.entry_m`` m) and its upstream zone
    (``fw.upstream_zone_m`` m in ``fw.upstream_zone_edges`` equal edges), drawn at x = fw_x m
    down to y_top m, where section 1 starts; at the freeway speed limit (km/h).

    Returns the last node and the last edge.
    """
    v = fw.speed_limit_kmh
    n = fw.lanes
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
    return prev, last


def _freeway_section(x: _Xml, spec: NetworkSpec, layout: Layout, ys: list[float],
                     fw_x: float, i: int, prev: str, last: str) -> tuple[str, str]:
    """Freeway section ``i`` (1-based, ``spec.section_length_m(i)`` m) with its ramps.

    Its interchange is centred on the cross street of intersection ``i`` (drawn at ``ys``,
    m): the deceleration lane and off-ramp, the mainline between the ramps, the on-ramp and
    acceleration lane, then the rest of the section. Continues from node ``prev`` and edge
    ``last``; adds the section to ``layout`` and returns its end node and last edge.
    """
    fw = spec.freeway
    assert fw is not None
    sec = spec.sections[i - 1]
    slay = SectionLayout(index=i, intersection=i, edges=[], length_m=spec.section_length_m(i),
                         lanes=fw.lanes)
    y_div = ys[i - 1] + fw.diverge_to_merge_m / 2
    y_mrg = ys[i - 1] - fw.diverge_to_merge_m / 2
    d_node, last = _diverge(x, fw, slay, sec.offramp, fw_x, y_div, prev, last,
                            free_right(spec, i))
    inc = spec.incident if (spec.incident and spec.incident.section == i) else None
    g_node, last = _between_ramps(x, fw, slay, sec.offramp, inc, fw_x, y_div, y_mrg, d_node,
                                  last)
    if inc:
        layout.incident_lane = inc.lane
        layout.incident_section = i
    s_node, last = _merge(x, fw, slay, sec.onramp, fw_x, y_mrg, _section_end_y(fw, ys, i),
                          g_node, last)
    layout.sections.append(slay)
    return s_node, last


def _diverge(x: _Xml, fw: FreewaySpec, slay: SectionLayout, offramp: bool, fw_x: float,
             y_div: float, prev: str, last: str, free_right_turn: bool = False
             ) -> tuple[str, str]:
    """The deceleration lane ``s{i}_dec`` (``fw.deceleration_lane_m`` m, with an auxiliary
    lane on the right when the section has an off-ramp) from ``prev`` to the diverge node
    ``D{i}`` at y_div m, and the off-ramp ``off{i}`` (``fw.offramp_m`` m, at
    ``fw.ramp_speed_kmh`` km/h) to ramp terminal ``R{i}``. With ``free_right_turn`` it has
    2 lanes: the right one turns free into its own lane 0 of the westbound link, the left one
    turns east and yields; else 1 lane that yields to the cross street both ways. Returns
    the diverge node and the deceleration-lane edge."""
    i = slay.index
    n = fw.lanes
    d_node = x.node(f'D{i}', fw_x, y_div)
    dec = _mainline(x, fw, f's{i}_dec', prev, d_node, n + (1 if offramp else 0),
                    fw.deceleration_lane_m)
    if offramp:
        _connect_widening(x, last, dec, n, extra_right=True)
        slay.offramp = x.edge(f'off{i}', d_node, f'R{i}', 1 + free_right_turn,
                              fw.ramp_speed_kmh, length=fw.offramp_m)
        x.con(dec, slay.offramp, 0, 0)
        if free_right_turn:
            x.con(dec, slay.offramp, 0, 1)
            x.con(slay.offramp, f'j{i}_W_link', 0, 0)
            x.con(slay.offramp, f'x{i}_east', 1, 0)
        else:   # one lane, yielding to the cross street both ways
            x.con(slay.offramp, f'j{i}_W_link', 0, 0)
            x.con(slay.offramp, f'x{i}_east', 0, 0)
    else:
        for lane in range(n):
            x.con(last, dec, lane, lane)
    slay.edges.append(dec)
    return d_node, dec


def _between_ramps(x: _Xml, fw: FreewaySpec, slay: SectionLayout, offramp: bool,
                   inc: IncidentSite | None, fw_x: float, y_div: float, y_mrg: float,
                   d_node: str, last: str) -> tuple[str, str]:
    """The mainline from the diverge (y_div, m) to the merge node ``G{i}`` (y_mrg, m):
    ``fw.diverge_to_merge_m`` m, as ``s{i}_mid`` or, around the incident site ``inc``, as
    ``s{i}_mid_a``, ``s{i}_inc`` (``inc.length_m`` m, ``inc.offset_after_diverge_m`` m after
    the diverge) and ``s{i}_mid_b``. Returns the merge node and the last edge."""
    i = slay.index
    n = fw.lanes
    off = 1 if offramp else 0
    g_node = x.node(f'G{i}', fw_x, y_mrg)
    pieces: list[tuple[str, float]]
    if inc:
        rest = fw.diverge_to_merge_m - inc.offset_after_diverge_m - inc.length_m
        pieces = [(f's{i}_mid_a', inc.offset_after_diverge_m), (f's{i}_inc', inc.length_m),
                  (f's{i}_mid_b', rest)]
    else:
        pieces = [(f's{i}_mid', fw.diverge_to_merge_m)]
    drop = inc.lane_drop if inc else None     # the junction type where the lane ends
    frm, yy = d_node, y_div
    first = True
    for eid, length in pieces:
        yy -= length
        kind = drop if (drop and eid == f's{i}_mid_a') else 'priority'
        to = g_node if eid == pieces[-1][0] else x.node(f'P{eid}', fw_x, yy, kind)
        narrow = drop is not None and eid == f's{i}_inc'
        e = _mainline(x, fw, eid, frm, to, n - 1 if narrow else n, length)
        if narrow:
            _connect_lane_drop(x, last, e, n, inc.lane)
        elif drop and last == f's{i}_inc':    # the lane starts again after the site
            for lane in range(n - 1):
                x.con(last, e, lane, lane if lane < inc.lane else lane + 1)
        else:
            for lane in range(n):
                x.con(last, e, lane + (off if first else 0), lane)
        first = False
        slay.edges.append(e)
        frm, last = to, e
    if inc:
        slay.incident_edge = f's{i}_inc'
    return g_node, last


def _connect_lane_drop(x: _Xml, frm: str, to: str, n: int, ended: int) -> None:
    """Connect ``n`` lanes to ``n - 1``: lane ``ended`` ends and joins the lane beside it
    (to its left, or to its right when it is the leftmost); the others go straight on."""
    partner = ended + 1 if ended + 1 < n else ended - 1
    for lane in range(n):
        src = partner if lane == ended else lane
        x.con(frm, to, lane, src if src < ended else src - 1)


def _merge(x: _Xml, fw: FreewaySpec, slay: SectionLayout, onramp: bool, fw_x: float,
           y_mrg: float, y_end: float, g_node: str, last: str) -> tuple[str, str]:
    """The on-ramp and the rest of the section, from the merge node (y_mrg, m) to ``S{i}``
    (y_end, m).

    With an on-ramp: the storage ``on{i}`` (``fw.onramp_storage_m`` m) from ramp terminal
    ``R{i}`` to the meter signal ``M{i}``, ``meter{i}`` (``fw.onramp_meter_to_merge_m`` m),
    both 1 lane at ``fw.ramp_speed_kmh`` km/h, then the acceleration lane ``s{i}_acc``
    (``fw.acceleration_lane_m`` m) that ends in a forced merge (or, with
    ``fw.onramp_merge`` ``zipper``, joins the right lane at a zipper node). Then
    ``s{i}_down`` to the end of the section (the rest of its ``slay.length_m`` m). Returns
    the end node and the last edge.
    """
    i = slay.index
    n = fw.lanes
    L = slay.length_m
    zipper = onramp and fw.onramp_merge == 'zipper'
    a_node = x.node(f'Acc{i}', fw_x, y_mrg - fw.acceleration_lane_m,
                    'zipper' if zipper else 'priority')
    if onramp:
        m_node = x.node(f'M{i}', fw_x - 60.0, y_mrg + 40.0, 'traffic_light')
        slay.onramp = x.edge(f'on{i}', f'R{i}', m_node, 1, fw.ramp_speed_kmh,
                             length=fw.onramp_storage_m)
        slay.onramp_meter_edge = x.edge(f'meter{i}', m_node, g_node, 1, fw.ramp_speed_kmh,
                                        length=fw.onramp_meter_to_merge_m)
        slay.meter_tls = m_node
        x.con(slay.onramp, slay.onramp_meter_edge, 0, 0)
        x.con(f'x{i}_toramp', slay.onramp, 0, 0)
        x.con(f'x{i}_west', slay.onramp, 1, 0)
        acc = _mainline(x, fw, f's{i}_acc', g_node, a_node, n + 1, fw.acceleration_lane_m)
        _connect_widening(x, last, acc, n, extra_right=False)
        x.con(slay.onramp_meter_edge, acc, 0, 0)
        slay.merge_edge = acc
        slay.edges.append(acc)
        down_len = L - fw.deceleration_lane_m - fw.diverge_to_merge_m \
            - fw.acceleration_lane_m
        s_node = x.node(f'S{i}', fw_x, y_end)
        down = _mainline(x, fw, f's{i}_down', a_node, s_node, n, down_len)
        for lane in range(n):  # the acceleration lane (0) ends: a forced merge
            x.con(acc, down, lane + 1, lane)
        if zipper:             # or it joins the right lane in turn
            x.con(acc, down, 0, 0)
    else:
        down_len = L - fw.deceleration_lane_m - fw.diverge_to_merge_m
        s_node = x.node(f'S{i}', fw_x, y_end)
        down = _mainline(x, fw, f's{i}_down', g_node, s_node, n, down_len)
        for lane in range(n):
            x.con(last, down, lane, lane)
    slay.edges.append(down)
    return s_node, down


def _freeway_exit(x: _Xml, fw: FreewaySpec, layout: Layout, fw_x: float, y_end: float,
                  prev: str, last: str) -> None:
    """The exit stretch ``fw_exit`` (``fw.exit_m`` m at the freeway speed limit, km/h) after
    the last section, which ends at y_end m; the freeway's entrance goes into ``layout``."""
    end = x.node('F_end', fw_x, y_end - fw.exit_m)
    layout.exit_edge = _mainline(x, fw, 'fw_exit', prev, end, fw.lanes, fw.exit_m)
    for lane in range(fw.lanes):
        x.con(last, layout.exit_edge, lane, lane)
    layout.entrances['freeway'] = layout.entry_edge
