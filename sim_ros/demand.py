"""Demand tables -> per-run flows -> SUMO routes.

The table (``config/demand.yaml``) gives every movement as a normal distribution
N(mean, sd) in veh/h. Each run draws its movement flows with its own seeded generator; at an
entrance approach the drawn flows are the input, at an inner approach only their ratios
matter. Routes are then enumerated through the network's decision points (freeway
diverges, ramp terminals, intersection approaches), each with the probability implied by the
drawn ratios, and written as SUMO ``<flow>`` elements with Poisson arrivals.

A vehicle uses the freeway at most once: after an off-ramp it does not take another
on-ramp. Freeway vehicles that travel the whole corridor get the flow id ``mainline`` so
the metrics can tell them apart.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path

import numpy as np

from ftc_contracts.config import ConfigError, Section, config_path, load_yaml

from .network import APPROACHES, LEAVES_BY, MOVEMENTS, Layout, NetworkSpec

Normal = tuple[float, float]
#: Ramp-terminal decision points and their options.
TERMINAL_OPTIONS = {'eastbound': ('onramp', 'east'), 'westbound': ('onramp', 'west'),
                    'offramp': ('west', 'east')}
MAINLINE_FLOW_ID = 'mainline'
#: Route flows below this rate (veh/h) are dropped as negligible.
MIN_ROUTE_RATE_VEH_H = 0.01


@dataclass(frozen=True)
class DemandTable:
    """Moderate-level demand: every value a (mean, sd) pair in veh/h."""

    freeway_input: Normal
    offramp_mean_veh_h: tuple[float, ...]
    #: terminal k -> point -> option -> (mean, sd)
    terminals: dict[int, dict[str, dict[str, Normal]]]
    #: intersection k -> approach -> movement -> (mean, sd)
    intersections: dict[int, dict[str, dict[str, Normal]]]
    source: str = ''


def _normal(s: Section, name: str) -> Normal:
    mu, sd = s.numbers(name, length=2, min=0)
    return (mu, sd)


def load_demand_table(path: str | Path | None = None) -> DemandTable:
    """Read ``demand.yaml``; errors name the file and key."""
    path = Path(path) if path is not None else config_path('demand.yaml')
    top = load_yaml(path)
    top.reject_unknown({'freeway', 'ramp_terminal', 'intersections'})
    fw = top.section('freeway')
    fw.reject_unknown({'input_veh_h', 'offramp_mean_veh_h'})
    terminals: dict[int, dict[str, dict[str, Normal]]] = {}
    for t in top.sections('ramp_terminal'):
        k = t.integer('intersection', min=1)
        t.reject_unknown({'intersection'} | set(TERMINAL_OPTIONS))
        points = {}
        for point, options in TERMINAL_OPTIONS.items():
            p = t.section(point)
            p.reject_unknown(set(options))
            points[point] = {o: _normal(p, o) for o in options if o in p}
        terminals[k] = points
    inters: dict[int, dict[str, dict[str, Normal]]] = {}
    for row in top.sections('intersections'):
        k = row.integer('intersection', min=1)
        row.reject_unknown({'intersection'} | set(APPROACHES))
        inters[k] = {}
        for d in APPROACHES:
            a = row.section(d)
            a.reject_unknown(set(MOVEMENTS))
            inters[k][d] = {m: _normal(a, m) for m in MOVEMENTS}
    return DemandTable(freeway_input=_normal(fw, 'input_veh_h'),
                       offramp_mean_veh_h=tuple(fw.numbers('offramp_mean_veh_h', min=0)),
                       terminals=terminals, intersections=inters, source=str(path))


@dataclass(frozen=True)
class DrawnDemand:
    """One run's flows (veh/h), drawn from the table and scaled by the demand factor."""

    freeway_input_veh_h: float
    offramp_mean_veh_h: tuple[float, ...]
    terminals: dict[int, dict[str, dict[str, float]]]
    intersections: dict[int, dict[str, dict[str, float]]]


def draw_demand(table: DemandTable, factor: float, rng: np.random.Generator | None
                ) -> DrawnDemand:
    """Draw every movement from N(mean, sd) (truncated at 0) and scale by ``factor``.

    With ``rng=None`` the means are used (the expected demand)."""
    def pick(n: Normal) -> float:
        mu, sd = n
        value = mu if rng is None or sd == 0 else float(rng.normal(mu, sd))
        return max(0.0, value) * factor

    # Fixed iteration order (sorted keys) keeps the draws reproducible for a seed.
    fw = pick(table.freeway_input)
    terms = {k: {p: {o: pick(v) for o, v in sorted(opts.items())}
                 for p, opts in sorted(points.items())}
             for k, points in sorted(table.terminals.items())}
    inters = {k: {d: {m: pick(row[d][m]) for m in MOVEMENTS} for d in APPROACHES}
              for k, row in sorted(table.intersections.items())}
    return DrawnDemand(fw, tuple(v * factor for v in table.offramp_mean_veh_h), terms, inters)


def mean_turning_ratios(table: DemandTable) -> dict[int, dict[str, dict[str, float]]]:
    """The planner's turning-ratio estimate y_m = mu_m / (mu_l + mu_t + mu_r)."""
    out = {}
    for k, row in table.intersections.items():
        out[k] = {}
        for d in APPROACHES:
            total = sum(row[d][m][0] for m in MOVEMENTS)
            out[k][d] = {m: (row[d][m][0] / total if total > 0 else 1 / 3) for m in MOVEMENTS}
    return out


@dataclass
class RouteFlow:
    """One route and its mean rate, veh/h."""

    flow_id: str
    edges: list[str]
    rate_veh_h: float
    origin: str


@dataclass
class _Walker:
    """Enumerates routes through the decision points of a network."""

    layout: Layout
    spec: NetworkSpec
    demand: DrawnDemand
    exit_prob: dict[int, float] = field(default_factory=dict)
    routes: list[RouteFlow] = field(default_factory=list)

    # -- ratios --------------------------------------------------------------------------
    def _ratios(self, flows: dict[str, float]) -> dict[str, float]:
        total = sum(flows.values())
        if total <= 0:
            return {o: 1.0 / len(flows) for o in flows}
        return {o: v / total for o, v in flows.items()}

    def _terminal(self, k: int, point: str, used_freeway: bool) -> dict[str, float]:
        flows = self.demand.terminals.get(k, {}).get(point, {})
        opts = dict(flows)
        if not self.spec.sections[k - 1].onramp or used_freeway:
            opts.pop('onramp', None)
        if not opts:
            fallback = 'east' if point != 'westbound' else 'west'
            return {fallback: 1.0}
        return self._ratios(opts)

    # -- walking -------------------------------------------------------------------------
    def emit(self, origin: str, edges: list[str], rate: float, mainline: bool) -> None:
        if rate < MIN_ROUTE_RATE_VEH_H:
            return
        fid = MAINLINE_FLOW_ID if mainline else f'{origin}_{len(self.routes)}'
        self.routes.append(RouteFlow(fid, list(edges), rate, origin))

    def freeway(self, origin: str, edges: list[str], i: int, rate: float,
                from_entry: bool) -> None:
        """Walk the freeway from the start of section ``i`` (1-based)."""
        n = len(self.layout.sections)
        if i > n:
            self.emit(origin, edges + [self.layout.exit_edge], rate, from_entry)
            return
        sec = self.layout.sections[i - 1]
        p = self.exit_prob.get(i, 0.0) if sec.offramp else 0.0
        dec, after = sec.edges[0], sec.edges[1:]
        if p > 0:
            self.offramp(origin, edges + [dec, sec.offramp], i, rate * p)
        self.freeway(origin, edges + [dec] + after, i + 1, rate * (1 - p), from_entry)

    def onramp(self, origin: str, edges: list[str], k: int, rate: float) -> None:
        sec = self.layout.sections[k - 1]
        tail = sec.edges[sec.edges.index(sec.merge_edge):]
        self.freeway(origin, edges + [sec.onramp, sec.onramp_meter_edge] + tail, k + 1, rate,
                     from_entry=False)

    def offramp(self, origin: str, edges: list[str], k: int, rate: float) -> None:
        for opt, y in self._terminal(k, 'offramp', True).items():
            if opt == 'west':
                self.approach(origin, edges, 'W', k, rate * y, used_freeway=True)
            else:
                self.emit(origin, edges + [f'x{k}_east'], rate * y, False)

    def terminal_eastbound(self, origin: str, edges: list[str], k: int, rate: float,
                           used_freeway: bool) -> None:
        for opt, y in self._terminal(k, 'eastbound', used_freeway).items():
            if opt == 'onramp':
                self.onramp(origin, edges, k, rate * y)
            else:
                self.emit(origin, edges + [f'x{k}_east'], rate * y, False)

    def approach(self, origin: str, edges: list[str], d: str, k: int, rate: float,
                 used_freeway: bool) -> None:
        inter = self.layout.intersections[k - 1]
        edges = edges + inter.approaches[d]
        K = len(self.layout.intersections)
        ratios = self._ratios(self.demand.intersections[k][d])
        for m, y in ratios.items():
            r = rate * y
            leg = LEAVES_BY[d][m]
            if leg == 'N' and k > 1:
                self.approach(origin, edges, 'N', k - 1, r, used_freeway)
            elif leg == 'S' and k < K:
                self.approach(origin, edges, 'S', k + 1, r, used_freeway)
            elif leg == 'E' and k <= len(self.layout.sections):
                self.terminal_eastbound(origin, edges + [f'x{k}_toramp'], k, r, used_freeway)
            else:
                self.emit(origin, edges + [f'j{k}_out_{leg}'], r, False)


def expected_onramp_flows(layout: Layout, spec: NetworkSpec, demand: DrawnDemand
                          ) -> dict[int, float]:
    """Mean on-ramp flow (veh/h) implied by the arterial demand, per section."""
    w = _Walker(layout, spec, demand)
    _walk_arterial(w)
    flows: dict[int, float] = {}
    for r in w.routes:
        for s in layout.sections:
            if s.onramp and s.onramp in r.edges:
                flows[s.index] = flows.get(s.index, 0.0) + r.rate_veh_h
    return flows


def _walk_arterial(w: _Walker) -> None:
    lay, dem = w.layout, w.demand
    K = len(lay.intersections)
    n_sec = len(lay.sections)
    for k in range(1, K + 1):
        row = dem.intersections[k]
        entr: list[tuple[str, str]] = [('E', f'W{k}')]
        if k == 1:
            entr.append(('S', 'N_end'))
        if k == K:
            entr.append(('N', 'S_end'))
        if k > n_sec:
            entr.append(('W', f'E{k}'))
        for d, origin in entr:
            w.approach(origin, [], d, k, sum(row[d].values()), used_freeway=False)
        if k <= n_sec:  # the east entrance arrives at the ramp terminal first
            flows = dem.terminals.get(k, {}).get('westbound', {})
            for opt, rate in flows.items():
                start = [f'x{k}_west']
                if opt == 'onramp' and lay.sections[k - 1].onramp:
                    w.onramp(f'E{k}', start, k, rate)
                elif opt == 'west':
                    w.approach(f'E{k}', start, 'W', k, rate, used_freeway=False)


def build_routes(layout: Layout, spec: NetworkSpec, demand: DrawnDemand) -> list[RouteFlow]:
    """Every route of the run with its mean rate (veh/h)."""
    w = _Walker(layout, spec, demand)
    if layout.sections:
        # On-ramp flows do not depend on the exits (no vehicle re-enters the freeway), so
        # they fix the exit probabilities first; then every route is walked with them.
        onramp = expected_onramp_flows(layout, spec, demand)
        flow = demand.freeway_input_veh_h
        for s in layout.sections:
            if s.offramp:
                sbar = demand.offramp_mean_veh_h[s.index - 1]
                w.exit_prob[s.index] = min(0.9, sbar / flow) if flow > 0 else 0.0
                flow -= flow * w.exit_prob[s.index]
            flow += onramp.get(s.index, 0.0)
    _walk_arterial(w)
    if layout.sections:
        w.freeway('freeway', [layout.entry_edge] + layout.upstream_edges, 1,
                  demand.freeway_input_veh_h, from_entry=True)
    return w.routes


#: Where SUMO inserts the vehicles that enter at the freeway entry: at a free place of the
#: 1.2 km insertion stretch (SUMO ``departPos="free"``: at its start while there is room
#: there). From the start alone the 5 lanes took only about 8,000-9,000 veh/h, and in the
#: high-demand scenarios up to 1,180 vehicles a run waited unseen to be inserted
#: (docs/CORRIDOR.md). T_t counts from the end of the stretch (``Trip.enter_s``).
FREEWAY_ENTRY_DEPART_POS = 'free'


def write_routes(path: Path, routes: list[RouteFlow], vtypes_xml: str, end_s: float) -> None:
    """Write the routes as SUMO flows with Poisson arrivals over [0, end_s)."""
    lines = ['<routes>', vtypes_xml]
    for r in routes:
        lines.append(f'  <route id="r_{r.flow_id}" edges="{" ".join(r.edges)}"/>')
    for r in sorted(routes, key=lambda r: r.flow_id):
        rate_s = r.rate_veh_h / 3600.0
        pos = (f' departPos="{FREEWAY_ENTRY_DEPART_POS}"' if r.origin == 'freeway' else '')
        head = (f'  <flow id="{r.flow_id}" route="r_{r.flow_id}" type="car" begin="0" '
                f'end="{end_s:.0f}" period="exp({rate_s:.6f})" departLane="best" '
                f'departSpeed="max"{pos}')
        if r.flow_id == MAINLINE_FLOW_ID:  # the metrics read SUMO's stop count of these
            lines.append(head + '>\n    <param key="has.tripinfo.device" value="true"/>\n'
                         '  </flow>')
        else:
            lines.append(head + '/>')
    lines.append('</routes>')
    path.write_text('\n'.join(lines) + '\n')


def check_table_covers(table: DemandTable, spec: NetworkSpec) -> None:
    """Refuse a demand table that lacks a row the network needs."""
    for k in range(1, spec.n_intersections + 1):
        if k not in table.intersections:
            raise ConfigError(f'{table.source}: intersections: no row for intersection {k} '
                              f'(network {spec.name!r} has {spec.n_intersections})')
    for i, s in enumerate(spec.sections, start=1):
        if s.offramp and i > len(table.offramp_mean_veh_h):
            raise ConfigError(f'{table.source}: freeway.offramp_mean_veh_h: no value for '
                              f'section {i}')
        if i not in table.terminals:
            raise ConfigError(f'{table.source}: ramp_terminal: no entry for intersection {i}')
    if not math.isfinite(table.freeway_input[0]):
        raise ConfigError(f'{table.source}: freeway.input_veh_h: not finite')
