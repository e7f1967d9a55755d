"""Demand tables -> per-run flows -> SUMO routes.

The table (``config/demand.yaml``) gives every movement as a normal distribution
N(mean, sd) in veh/h. Each run draws its movement flows with its own seeded generator; at an
entrance approach the drawn flows are the input, at an inner approach only their ratios
matter. Routes are then enumerated through the network's decision points (freeway
diverges, ramp terminals, intersection approaches), each with the probability implied by the
drawn ratios, and written as SUMO ``<flow>`` elements with Poisson arrivals.

A table may carry a :class:`DemandProfile` (field data, ``sim_ros.field_data``): the
freeway input, off-ramp and on-ramp flows per interval. The run then draws one demand per
interval (:func:`draw_profile`) and writes one ``<flow>`` per route and interval, with its
begin and end (:func:`write_profile_routes`); without a profile the flows are constant.

A vehicle uses the freeway at most once: after an off-ramp it does not take another
on-ramp. Freeway vehicles that travel the whole corridor get the flow id ``mainline`` so
the metrics can tell them apart.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from pathlib import Path

import numpy as np

from arterial_ros.planner import turning_ratios_from_means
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
class DemandProfile:
    """Time-varying freeway demand: one (mean, sd) flow, veh/h, per interval.

    Interval i covers run time [i * interval_s, (i + 1) * interval_s), s. The freeway input
    and the off-ramp flows replace the table's constant ones in each interval; an on-ramp's
    flow is met by scaling the arterial traffic that turns onto it (:func:`fit_onramps`).
    Sections without a series keep the table's values.
    """

    interval_s: float
    freeway_input: tuple[Normal, ...]
    #: section -> one (mean, sd) per interval, veh/h
    offramps: dict[int, tuple[Normal, ...]] = field(default_factory=dict)
    onramps: dict[int, tuple[Normal, ...]] = field(default_factory=dict)
    #: time of day of run time 0, HH:MM (information only)
    start_time: str = '00:00'

    @property
    def n_intervals(self) -> int:
        return len(self.freeway_input)


@dataclass(frozen=True)
class DemandTable:
    """Moderate-level demand: every value a (mean, sd) pair in veh/h.

    With a :attr:`profile` the freeway flows vary per interval; the constant values are
    then their means over the profile (the planner's historical demand)."""

    freeway_input: Normal
    offramp_mean_veh_h: tuple[float, ...]
    #: terminal k -> point -> option -> (mean, sd)
    terminals: dict[int, dict[str, dict[str, Normal]]]
    #: intersection k -> approach -> movement -> (mean, sd)
    intersections: dict[int, dict[str, dict[str, Normal]]]
    source: str = ''
    profile: DemandProfile | None = None


#: the largest flow a demand file may give, veh/h: ten lanes at 3,000 veh/h/lane, beyond
#: what any entry, ramp or movement carries (a typo of a few zeros is refused by name, not
#: met by SUMO inserting without end)
MAX_FLOW_VEH_H = 30_000.0


def _normal(s: Section, name: str) -> Normal:
    mu, sd = s.numbers(name, length=2, min=0, max=MAX_FLOW_VEH_H)
    return (mu, sd)


def _series(s: Section, name: str) -> tuple[Normal, ...]:
    value = s.raw(name)
    if not isinstance(value, list) or not value:
        raise s.error(f'expected a list of [mean, sd] pairs, got {value!r}', name)
    out = []
    for i, pair in enumerate(value):
        if not isinstance(pair, list) or len(pair) != 2:
            raise s.error(f'expected [mean, sd], got {pair!r}', f'{name}[{i}]')
        out.append(tuple(s.check_number(v, f'{name}[{i}][{j}]', min=0, max=MAX_FLOW_VEH_H)
                         for j, v in enumerate(pair)))
    return tuple(out)


def _read_profile(s: Section) -> DemandProfile:
    s.reject_unknown({'interval_s', 'start_time', 'freeway_input_veh_h', 'offramps',
                      'onramps'})
    fw = _series(s, 'freeway_input_veh_h')
    ramps: dict[str, dict[int, tuple[Normal, ...]]] = {'offramps': {}, 'onramps': {}}
    for kind, series in ramps.items():
        for row in (s.sections(kind) if kind in s else []):
            row.reject_unknown({'section', 'veh_h'})
            k = row.integer('section', min=1)
            if k in series:
                raise row.error(f'section {k} given twice', 'section')
            series[k] = _series(row, 'veh_h')
            if len(series[k]) != len(fw):
                raise row.error(f'{len(series[k])} intervals, freeway_input_veh_h has '
                                f'{len(fw)}', 'veh_h')
    return DemandProfile(interval_s=s.number('interval_s', min=1), freeway_input=fw,
                         offramps=ramps['offramps'], onramps=ramps['onramps'],
                         start_time=s.string('start_time', '00:00'))


def load_demand_table(path: str | Path | None = None) -> DemandTable:
    """Read ``demand.yaml`` (or a demand file with a ``profile``); errors name the file and
    key."""
    path = Path(path) if path is not None else config_path('demand.yaml')
    top = load_yaml(path)
    top.reject_unknown({'freeway', 'ramp_terminal', 'intersections', 'profile'})
    fw = top.section('freeway')
    fw.reject_unknown({'input_veh_h', 'offramp_mean_veh_h'})
    terminals: dict[int, dict[str, dict[str, Normal]]] = {}
    for t in top.sections('ramp_terminal'):
        k = t.integer('intersection', min=1)
        if k in terminals:   # the later row would replace the first without a word
            raise t.error(f'intersection {k} given twice', 'intersection')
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
        if k in inters:
            raise row.error(f'intersection {k} given twice', 'intersection')
        row.reject_unknown({'intersection'} | set(APPROACHES))
        inters[k] = {}
        for d in APPROACHES:
            a = row.section(d)
            a.reject_unknown(set(MOVEMENTS))
            inters[k][d] = {m: _normal(a, m) for m in MOVEMENTS}
    return DemandTable(freeway_input=_normal(fw, 'input_veh_h'),
                       offramp_mean_veh_h=tuple(fw.numbers('offramp_mean_veh_h', min=0,
                                                           max=MAX_FLOW_VEH_H)),
                       terminals=terminals, intersections=inters, source=str(path),
                       profile=_read_profile(top.section('profile')) if 'profile' in top
                       else None)


@dataclass(frozen=True)
class DrawnDemand:
    """One run's flows (veh/h), drawn from the table and scaled by the demand factor."""

    freeway_input_veh_h: float
    offramp_mean_veh_h: tuple[float, ...]
    terminals: dict[int, dict[str, dict[str, float]]]
    intersections: dict[int, dict[str, dict[str, float]]]


def _pick(n: Normal, factor: float, rng: np.random.Generator | None) -> float:
    """One flow drawn from N(mean, sd), truncated at 0, times ``factor``, veh/h (the mean
    with ``rng=None`` or sd 0, and then no random number is used)."""
    mu, sd = n
    value = mu if rng is None or sd == 0 else float(rng.normal(mu, sd))
    return max(0.0, value) * factor


def draw_demand(table: DemandTable, factor: float, rng: np.random.Generator | None
                ) -> DrawnDemand:
    """Draw every movement from N(mean, sd) (truncated at 0) and scale by ``factor``.

    With ``rng=None`` the means are used (the expected demand)."""
    def pick(n: Normal) -> float:
        return _pick(n, factor, rng)

    # Fixed iteration order (sorted keys) keeps the draws reproducible for a seed.
    fw = pick(table.freeway_input)
    terms = {k: {p: {o: pick(v) for o, v in sorted(opts.items())}
                 for p, opts in sorted(points.items())}
             for k, points in sorted(table.terminals.items())}
    inters = {k: {d: {m: pick(row[d][m]) for m in MOVEMENTS} for d in APPROACHES}
              for k, row in sorted(table.intersections.items())}
    return DrawnDemand(fw, tuple(v * factor for v in table.offramp_mean_veh_h), terms, inters)


def mean_turning_ratios(table: DemandTable) -> dict[int, dict[str, dict[str, float]]]:
    """The planner's turning-ratio estimate y_m = mu_m / (mu_l + mu_t + mu_r) of every
    approach (:func:`arterial_ros.planner.turning_ratios_from_means`); an approach without
    traffic gets 1/3 each (any ratios give its zero demands)."""
    out = {}
    for k, row in table.intersections.items():
        out[k] = {}
        for d in APPROACHES:
            means = [row[d][m][0] for m in MOVEMENTS]
            out[k][d] = (turning_ratios_from_means(*means) if sum(means) > 0
                         else dict.fromkeys(MOVEMENTS, 1 / 3))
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


def fit_onramps(layout: Layout, spec: NetworkSpec, demand: DrawnDemand,
                target_veh_h: dict[int, float]) -> DrawnDemand:
    """``demand`` with its ramp terminals changed so that the expected flow onto the on-ramp
    of each section in ``target_veh_h`` is that target, veh/h.

    Section k's on-ramp takes a share y of the eastbound traffic that reaches its ramp
    terminal from the arterial (a, veh/h) plus the westbound on-ramp flow w from the east
    entrance: a y + w. Both parts are scaled by target / (a y + w), the share capped at 1
    and the rest added to w (with a y + w = 0: the share target / a, capped, then w). The
    traffic that reaches a terminal does not depend on any terminal's on-ramp options
    (who takes an on-ramp has used the freeway and takes none again), so one walk with
    every targeted share at 1 and no westbound on-ramp flow gives every a."""
    if not target_veh_h:
        return demand
    probe = dict(demand.terminals)
    for k in target_veh_h:
        points = dict(probe.get(k, {}))
        points['eastbound'] = {'onramp': 1.0, 'east': 0.0}
        points['westbound'] = {o: v for o, v in points.get('westbound', {}).items()
                               if o != 'onramp'}
        probe[k] = points
    arriving = expected_onramp_flows(layout, spec, replace(demand, terminals=probe))
    terminals = dict(demand.terminals)
    for k, target in target_veh_h.items():
        points = dict(terminals.get(k, {}))
        east = points.get('eastbound', {})
        a = arriving.get(k, 0.0)
        total = east.get('onramp', 0.0) + east.get('east', 0.0)
        y = east.get('onramp', 0.0) / total if total > 0 else 0.0
        west = dict(points.get('westbound', {}))
        w = west.get('onramp', 0.0)
        now = a * y + w
        if now > 0:
            share = min(1.0, y * target / now)
        else:
            share = min(1.0, target / a) if a > 0 else 0.0
        west['onramp'] = max(0.0, target - a * share)
        points['eastbound'] = {'onramp': share, 'east': 1.0 - share}
        points['westbound'] = west
        terminals[k] = points
    return replace(demand, terminals=terminals)


def draw_profile(table: DemandTable, factor: float, rng: np.random.Generator | None,
                 layout: Layout, spec: NetworkSpec, duration_s: float
                 ) -> list[tuple[float, float, DrawnDemand]]:
    """One drawn demand per profile interval over [0, duration_s): (begin s, end s, demand).

    The arterial and the ramp terminals are drawn once (:func:`draw_demand`, the same
    draws as a table without a profile); then, interval by interval, the freeway input,
    the off-ramp flows and the on-ramp targets (section order), each from N(mean, sd) and
    times ``factor``, veh/h. Refuses a profile shorter than ``duration_s``."""
    prof = table.profile
    if prof is None:
        raise ValueError(f'{table.source}: the demand table has no profile')
    n = math.ceil(duration_s / prof.interval_s - 1e-9)
    if n > prof.n_intervals:
        raise ConfigError(f'{table.source}: profile: {prof.n_intervals} intervals of '
                          f'{prof.interval_s:g} s cover {prof.n_intervals * prof.interval_s:g}'
                          f' s, the run needs {duration_s:g} s')
    base = draw_demand(table, factor, rng)
    out = []
    for i in range(n):
        off = list(base.offramp_mean_veh_h)
        for k, series in sorted(prof.offramps.items()):
            off[k - 1] = _pick(series[i], factor, rng)
        drawn = replace(base, freeway_input_veh_h=_pick(prof.freeway_input[i], factor, rng),
                        offramp_mean_veh_h=tuple(off))
        targets = {k: _pick(series[i], factor, rng)
                   for k, series in sorted(prof.onramps.items())}
        out.append((i * prof.interval_s, min(duration_s, (i + 1) * prof.interval_s),
                    fit_onramps(layout, spec, drawn, targets)))
    return out


#: Where SUMO inserts the vehicles that enter at the freeway entry: at a free place of the
#: 1.2 km insertion stretch (SUMO ``departPos="free"``: at its start while there is room
#: there). From the start alone the 5 lanes took only about 8,000-9,000 veh/h, and in the
#: high-demand scenarios up to 1,180 vehicles a run waited unseen to be inserted
#: (docs/CORRIDOR.md). T_t counts from the end of the stretch (``Trip.enter_s``).
FREEWAY_ENTRY_DEPART_POS = 'free'


def _route_xml(route_id: str, edges: list[str]) -> str:
    return f'  <route id="r_{route_id}" edges="{" ".join(edges)}"/>'


def _flow_xml(flow_id: str, route_id: str, r: RouteFlow, begin_s: float, end_s: float) -> str:
    """One SUMO ``<flow>`` of route ``r_<route_id>``: Poisson arrivals at ``r``'s rate over
    [begin_s, end_s), s."""
    rate_veh_s = r.rate_veh_h / 3600.0
    pos = (f' departPos="{FREEWAY_ENTRY_DEPART_POS}"' if r.origin == 'freeway' else '')
    head = (f'  <flow id="{flow_id}" route="r_{route_id}" type="car" begin="{begin_s:.0f}" '
            f'end="{end_s:.0f}" period="exp({rate_veh_s:.6f})" departLane="best" '
            f'departSpeed="max"{pos}')
    if route_id == MAINLINE_FLOW_ID:  # the metrics read SUMO's stop count of these
        return head + '>\n    <param key="has.tripinfo.device" value="true"/>\n  </flow>'
    return head + '/>'


def write_routes(path: Path, routes: list[RouteFlow], vtypes_xml: str, end_s: float) -> None:
    """Write the routes as SUMO flows with Poisson arrivals over [0, end_s)."""
    lines = ['<routes>', vtypes_xml]
    lines += [_route_xml(r.flow_id, r.edges) for r in routes]
    lines += [_flow_xml(r.flow_id, r.flow_id, r, 0, end_s)
              for r in sorted(routes, key=lambda r: r.flow_id)]
    lines.append('</routes>')
    path.write_text('\n'.join(lines) + '\n')


def write_profile_routes(path: Path, intervals: list[tuple[float, float, list[RouteFlow]]],
                         vtypes_xml: str) -> None:
    """Write the routes of each interval (begin s, end s, routes) as SUMO flows with Poisson
    arrivals over [begin, end), in time order.

    A route is declared once, by its edges: ``r_mainline`` for the freeway's whole length
    (the metrics' mainline route), ``r_<origin>_<n>`` for the others. Its flow in interval i
    is ``<route>.<i>``, so that the mainline's vehicles are still ``mainline.<...>``."""
    ids: dict[tuple[str, ...], str] = {}
    for _, _, routes in intervals:
        for r in routes:
            if tuple(r.edges) not in ids:
                ids[tuple(r.edges)] = (MAINLINE_FLOW_ID if r.flow_id == MAINLINE_FLOW_ID
                                       else f'{r.origin}_{len(ids)}')
    lines = ['<routes>', vtypes_xml]
    lines += [_route_xml(rid, list(edges)) for edges, rid in ids.items()]
    for i, (begin_s, end_s, routes) in enumerate(intervals):
        named = sorted(((ids[tuple(r.edges)], r) for r in routes), key=lambda x: x[0])
        lines += [_flow_xml(f'{rid}.{i}', rid, r, begin_s, end_s) for rid, r in named]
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
        given = table.terminals[i]
        for point in ('eastbound', 'westbound'):
            if not s.onramp and 'onramp' in given.get(point, {}):
                raise ConfigError(f'{table.source}: ramp_terminal: intersection {i}: '
                                  f'{point}.onramp: section {i} has no on-ramp in network '
                                  f'{spec.name!r} (its flow would vanish)')
        if not s.offramp and given.get('offramp'):
            raise ConfigError(f'{table.source}: ramp_terminal: intersection {i}: offramp: '
                              f'section {i} has no off-ramp in network {spec.name!r}')
    if table.profile is not None:
        for ramp, series in (('onramp', table.profile.onramps),
                             ('offramp', table.profile.offramps)):
            for k in series:
                if not (k <= len(spec.sections) and getattr(spec.sections[k - 1], ramp)):
                    raise ConfigError(f'{table.source}: profile.{ramp}s: section {k} has no '
                                      f'{ramp} in network {spec.name!r}')
    if not math.isfinite(table.freeway_input[0]):
        raise ConfigError(f'{table.source}: freeway.input_veh_h: not finite')
    check_lane_flows(table, spec)


#: the most a freeway entry's lane is taken to carry, veh/h: capacity is about 2,000-2,400;
#: a flow above this is a unit slip (e.g. PeMS counts per 5-minute sample given as veh/h)
MAX_LANE_FLOW_VEH_H = 3_000.0


def check_lane_flows(table: DemandTable, spec: NetworkSpec) -> None:
    """Refuse a freeway input (constant or per interval) above :data:`MAX_LANE_FLOW_VEH_H`
    per lane of the network's freeway: SUMO would queue the excess at the entry without an
    end, and the run would count it as delay."""
    if spec.freeway is None:
        return
    lanes = spec.freeway.lanes
    flows = [] if table.profile is None else [  # an interval's before the mean of them
        (f'profile.freeway_input[{i}]', mu)
        for i, (mu, _sd) in enumerate(table.profile.freeway_input)]
    flows.append(('freeway.input_veh_h', table.freeway_input[0]))
    for name, mu in flows:
        if mu > MAX_LANE_FLOW_VEH_H * lanes:
            raise ConfigError(
                f'{table.source}: {name}: {mu:g} veh/h is {mu / lanes:,.0f} veh/h per lane of '
                f'the {lanes} freeway lanes of network {spec.name!r}, above '
                f'{MAX_LANE_FLOW_VEH_H:,.0f}: a flow in the wrong unit? (PeMS station files '
                'give vehicles per 5-minute sample)')
