"""Rows of the ROS interface <-> the plain values of the cores, and command checking.

Pure: no rclpy, no simulator.  :mod:`ftc_contracts.ros.interfaces` defines the topics and their
layouts; this module turns :class:`SectionReading`, :class:`IntersectionReading`, signal
states and :class:`Commands` into the rows of those layouts and back, so that the nodes,
the bag readers and the tests share one conversion.  Units as in the field names.

Commands coming from the outside are checked by :func:`check_commands` before the
simulator applies them (a NaN, out-of-range or wrong-length command is rejected with an
:class:`InterfaceError` that names the field), and the simulator itself enforces the
+-10 km/h per-cycle VSL change (:func:`rate_limited_kmh`).
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math

from . import interfaces as itf
from ..control import (RM_RED_S, SPEED_LIMIT_MIN_KMH, SPEED_LIMIT_STEP_KMH, Commands,
                       ControlledSection, SectionCommand)
from ..readings import IntersectionReading, SectionReading
from ..signals import ApproachDemands, IntersectionSignalState, SignalPlan

#: Largest ramp-meter red time a command may ask for, s (the paper's set ends at 6 s).
RED_MAX_S = max(RM_RED_S)
#: Largest change of a section's speed limit from one cycle to the next, km/h.
VSL_MAX_CHANGE_KMH = SPEED_LIMIT_STEP_KMH


#: A freeway section as the layout topic describes it: what a controller sees of it.
SectionInfo = ControlledSection


@dataclass(frozen=True)
class ScenarioInfo:
    """The running scenario as the scenario topic describes it (times s, speed km/h)."""

    seed: int
    duration_s: float
    warmup_s: float
    control_period_s: float
    demand_factor: float
    incident: tuple[float, float] | None
    freeway_speed_kmh: float


@dataclass(frozen=True)
class Actuators:
    """The actuator settings of one section in force (the simulator's own record)."""

    speed_limit_kmh: float
    ramp_red_s: float = 0.0
    lc_advice: bool = False


# -- layout and scenario ---------------------------------------------------------------
def layout_rows(layout) -> list[dict[str, float]]:
    """Rows of :data:`interfaces.LAYOUT` from a ``sim_ros.network.Layout``."""
    return [dict(section=s.index, length_m=s.length_m, lanes=s.lanes,
                 has_onramp=float(bool(s.onramp)), has_offramp=float(bool(s.offramp)),
                 intersection=s.intersection) for s in layout.sections]


def sections_from_rows(rows: Sequence[Mapping[str, float]]) -> list[SectionInfo]:
    by = itf.rows_by_index(rows, 'section', itf.LAYOUT.name)
    return [SectionInfo(i, r['length_m'], int(r['lanes']), bool(r['has_onramp']),
                        bool(r['has_offramp']), int(r['intersection']))
            for i, r in sorted(by.items())]


def scenario_row(plan, settings, freeway_speed_kmh: float) -> dict[str, float]:
    """The row of :data:`interfaces.SCENARIO` of a ``RunPlan``."""
    inc = plan.incident
    return dict(seed=plan.seed, duration_s=plan.scenario.duration_s,
                warmup_s=plan.scenario.warmup_s, control_period_s=settings.control_period_s,
                demand_factor=plan.demand_factor, has_incident=float(inc is not None),
                incident_start_s=inc.start_s if inc else 0.0,
                incident_end_s=inc.end_s if inc else 0.0,
                freeway_speed_kmh=freeway_speed_kmh)


def scenario_from_row(row: Mapping[str, float]) -> ScenarioInfo:
    inc = (row['incident_start_s'], row['incident_end_s']) if row['has_incident'] else None
    return ScenarioInfo(int(row['seed']), row['duration_s'], row['warmup_s'],
                        row['control_period_s'], row['demand_factor'], inc,
                        row['freeway_speed_kmh'])


# -- state -----------------------------------------------------------------------------
def section_state_rows(readings: Sequence[SectionReading],
                       actuators: Mapping[int, Actuators]) -> list[dict[str, float]]:
    """Rows of :data:`interfaces.SECTION_STATE`: readings plus the settings in force.

    The travel times are carried as their mean and count (mean 0 when none crossed)."""
    rows = []
    for r in readings:
        times = r.travel_times_s
        act = actuators.get(r.index, Actuators(r.speed_limit_kmh))
        rows.append(dict(
            section=r.index, time_s=r.time_s, density_veh_km=r.density_veh_km,
            inflow_veh_h=r.inflow_veh_h, outflow_veh_h=r.outflow_veh_h,
            onramp_flow_veh_h=r.onramp_flow_veh_h, offramp_flow_veh_h=r.offramp_flow_veh_h,
            onramp_queue_m=r.onramp_queue_m, closed_lanes=r.closed_lanes,
            mean_travel_time_s=sum(times) / len(times) if times else 0.0,
            travel_time_count=len(times), speed_limit_kmh=r.speed_limit_kmh,
            ramp_red_s=act.ramp_red_s, lc_advice=float(act.lc_advice), length_m=r.length_m,
            offramp_queue_m=r.offramp_queue_m, merge_occupancy_pct=r.merge_occupancy_pct,
            onramp_arrivals_veh_h=r.onramp_arrivals_veh_h))
    return rows


def readings_from_rows(rows: Sequence[Mapping[str, float]]
                       ) -> tuple[list[SectionReading], dict[int, Actuators]]:
    """Section readings (in section order) and the actuator settings they report.

    A reading's ``travel_times_s`` holds the cycle's mean travel time once (empty when no
    vehicle crossed): the reward uses only the mean."""
    by = itf.rows_by_index(rows, 'section', itf.SECTION_STATE.name)
    readings, acts = [], {}
    for i, r in sorted(by.items()):
        times = (r['mean_travel_time_s'],) if r['travel_time_count'] > 0 else ()
        readings.append(SectionReading(
            index=i, time_s=r['time_s'], density_veh_km=r['density_veh_km'],
            inflow_veh_h=r['inflow_veh_h'], outflow_veh_h=r['outflow_veh_h'],
            onramp_flow_veh_h=r['onramp_flow_veh_h'],
            offramp_flow_veh_h=r['offramp_flow_veh_h'], onramp_queue_m=r['onramp_queue_m'],
            closed_lanes=int(r['closed_lanes']), travel_times_s=times,
            speed_limit_kmh=r['speed_limit_kmh'], length_m=r['length_m'],
            offramp_queue_m=r['offramp_queue_m'], merge_occupancy_pct=r['merge_occupancy_pct'],
            onramp_arrivals_veh_h=r['onramp_arrivals_veh_h']))
        acts[i] = Actuators(r['speed_limit_kmh'], r['ramp_red_s'], bool(r['lc_advice']))
    return readings, acts


def intersection_rows(readings: Sequence[IntersectionReading]) -> list[dict[str, float]]:
    rows = []
    for r in readings:
        row = dict(intersection=r.index, time_s=r.time_s)
        row.update({f'count_{d}_veh_h': r.counts_veh_h[d] for d in itf.APPROACHES})
        row.update({f'queue_{d}_m': r.queue_m[d] for d in itf.APPROACHES})
        greens = r.green_ahead_s or (-1.0,) * 5
        row.update({f'green_ahead_{j}_s': g for j, g in enumerate(greens, 1)})
        rows.append(row)
    return rows


def intersections_from_rows(rows: Sequence[Mapping[str, float]]
                            ) -> list[IntersectionReading]:
    by = itf.rows_by_index(rows, 'intersection', itf.INTERSECTION_STATE.name)
    return [IntersectionReading(k, r['time_s'],
                                {d: r[f'count_{d}_veh_h'] for d in itf.APPROACHES},
                                {d: r[f'queue_{d}_m'] for d in itf.APPROACHES},
                                _green_ahead(r))
            for k, r in sorted(by.items())]


def _green_ahead(row: Mapping[str, float]) -> tuple[float, ...]:
    """The row's green_ahead_j_s; -1 (unknown) gives ()."""
    greens = tuple(row[f'green_ahead_{j}_s'] for j in range(1, 6))
    return () if any(g < 0 for g in greens) else greens


# -- the freeway's speed field ------------------------------------------------------------
def speed_rows(bin_start_s: float, start_m: Sequence[float], length_m: Sequence[float],
               speeds_kmh: Sequence[float]) -> list[dict[str, float]]:
    """One minute of the speed field as ``FREEWAY_SPEEDS`` rows (NaN, an empty edge: -1)."""
    return [dict(edge=j, bin_start_s=bin_start_s, start_m=x, length_m=length,
                 speed_kmh=-1.0 if v != v else v)
            for j, (x, length, v) in enumerate(zip(start_m, length_m, speeds_kmh))]


# -- signal plans ----------------------------------------------------------------------
def plan_rows(time_s: float, planned_at_s: float,
              states: Sequence[IntersectionSignalState]) -> list[dict[str, float]]:
    """Rows of :data:`interfaces.SIGNAL_PLAN`: the plans in force after ``time_s``."""
    rows = []
    for st in states:
        p = st.plan
        row = dict(intersection=st.index, time_s=time_s, planned_at_s=planned_at_s,
                   cycle_s=p.cycle_s, dominant_phase=p.dominant_phase,
                   flow_ratio_total=p.y_total)
        row.update({f'green_{j + 1}_s': g for j, g in enumerate(p.greens_s)})
        row.update({f'flow_ratio_{j + 1}': y for j, y in enumerate(p.flow_ratios)})
        row.update({f'demand_{d}_veh_h': st.estimated[d] for d in itf.APPROACHES})
        rows.append(row)
    return rows


def signal_states_from_rows(rows: Sequence[Mapping[str, float]]
                            ) -> tuple[float, float, tuple[IntersectionSignalState, ...]]:
    """(time_s, planned_at_s, signal states) of a plan message."""
    topic = itf.SIGNAL_PLAN.name
    by = itf.rows_by_index(rows, 'intersection', topic)
    if not by:
        raise itf.InterfaceError(topic, 'no intersection rows')
    states = []
    for k, r in sorted(by.items()):
        greens = tuple(r[f'green_{j}_s'] for j in range(1, 6))
        if any(g < 0 for g in greens) or r['cycle_s'] <= 0:
            raise itf.InterfaceError(topic, 'negative green or non-positive cycle', row=k,
                                     row_label='intersection')
        if r['dominant_phase'] not in (1, 2, 3, 4, 5):
            raise itf.InterfaceError(topic, f"{r['dominant_phase']!r} is not a phase 1..5",
                                     row=k, field='dominant_phase', row_label='intersection')
        plan = SignalPlan(cycle_s=r['cycle_s'], greens_s=greens,
                          dominant_phase=int(r['dominant_phase']),
                          flow_ratios=tuple(r[f'flow_ratio_{j}'] for j in range(1, 6)),
                          y_total=r['flow_ratio_total'])
        try:
            est = ApproachDemands(*(r[f'demand_{d}_veh_h'] for d in itf.APPROACHES))
        except ValueError as exc:
            raise itf.InterfaceError(topic, str(exc), row=k, row_label='intersection') from exc
        states.append(IntersectionSignalState(k, plan, est))
    first = next(iter(by.values()))
    return first['time_s'], first['planned_at_s'], tuple(states)


# -- commands --------------------------------------------------------------------------
def command_rows(time_s: float, commands: Commands, sections: Sequence[SectionInfo],
                 current: Mapping[int, Actuators], freeway_speed_kmh: float,
                 upstream_kmh: float) -> tuple[list[dict[str, float]], dict[str, float]]:
    """(section rows, corridor row) of a controller's :class:`Commands`.

    A field the controller left as None is filled with the setting in force
    (``current``, from the state it answers), so the message always holds every section.
    """
    rows = []
    for s in sections:
        c = commands.sections.get(s.index, SectionCommand())
        now = current.get(s.index, Actuators(freeway_speed_kmh))
        red = c.ramp_red_s if c.ramp_red_s is not None else now.ramp_red_s
        lc = c.lc_advice if c.lc_advice is not None else now.lc_advice
        rows.append(dict(section=s.index, time_s=time_s,
                         speed_limit_kmh=(c.speed_limit_kmh if c.speed_limit_kmh is not None
                                          else now.speed_limit_kmh),
                         ramp_red_s=red if s.has_onramp else 0.0,
                         lc_advice=float(bool(lc) and s.has_onramp)))
    up = commands.upstream_speed_kmh if commands.upstream_speed_kmh is not None else upstream_kmh
    corridor = dict(time_s=time_s, upstream_speed_limit_kmh=up,
                    upstream_zone_length_m=commands.upstream_length_m or 0.0,
                    incident_lc_advice=float(bool(commands.incident_lc_advice)))
    return rows, corridor


def _flag(topic: str, section, field: str, value: float) -> bool:
    if value not in (0.0, 1.0):
        raise itf.InterfaceError(topic, f'{value!r} is not 0 or 1', row=section, field=field,
                                 row_label='section')
    return bool(value)


def _in_range(topic: str, section, field: str, value: float, low: float,
              high: float) -> float:
    if not low <= value <= high:
        raise itf.InterfaceError(topic, f'{value!r} is outside [{low:g}, {high:g}]',
                                 row=section, field=field, row_label='section')
    return value


def rate_limited_kmh(previous_kmh: float, wanted_kmh: float) -> float:
    """``wanted_kmh`` moved at most :data:`VSL_MAX_CHANGE_KMH` away from the previous."""
    return min(previous_kmh + VSL_MAX_CHANGE_KMH,
               max(previous_kmh - VSL_MAX_CHANGE_KMH, wanted_kmh))


@dataclass(frozen=True)
class CheckedCommands:
    """Commands that passed :func:`check_commands`, to apply; notes on what was enforced."""

    commands: Commands
    applied: dict[int, Actuators]
    upstream_kmh: float
    incident_lc_advice: bool
    notes: tuple[str, ...]


def check_commands(section_rows: Sequence[Mapping[str, float]], corridor: Mapping[str, float],
                   sections: Sequence[SectionInfo], current: Mapping[int, Actuators],
                   freeway_speed_kmh: float, upstream_kmh: float) -> CheckedCommands:
    """Check commands received for the next cycle against the layout and the limits.

    Every section must have exactly one row; a speed limit must lie in
    [60, freeway speed] km/h (a change beyond +-10 km/h from the limit in force is cut to
    +-10, and noted); a red time in [0, 6] s and 0 where there is no on-ramp; flags 0 or 1.
    The returned :class:`Commands` hold None for every setting that does not change, so
    that applying them only touches what the command changes.

    Raises:
        InterfaceError: The first violation, naming topic, section and field.
    """
    topic = itf.SECTION_COMMANDS.name
    by = itf.rows_by_index(section_rows, 'section', topic)
    want = {s.index for s in sections}
    if set(by) != want:
        raise itf.InterfaceError(topic, f'sections {sorted(by)} do not match the layout\'s '
                                        f'{sorted(want)}', field='section')
    notes, out, applied = [], {}, {}
    for s in sections:
        r = by[s.index]
        now = current.get(s.index, Actuators(freeway_speed_kmh))
        v = _in_range(topic, s.index, 'speed_limit_kmh', r['speed_limit_kmh'],
                      SPEED_LIMIT_MIN_KMH, freeway_speed_kmh)
        limited = rate_limited_kmh(now.speed_limit_kmh, v)
        if limited != v:
            notes.append(f'section {s.index}: speed limit {v:g} km/h cut to {limited:g} '
                         f'(at most {VSL_MAX_CHANGE_KMH:g} km/h per cycle)')
        red = _in_range(topic, s.index, 'ramp_red_s', r['ramp_red_s'], 0.0, RED_MAX_S)
        lc = _flag(topic, s.index, 'lc_advice', r['lc_advice'])
        if not s.has_onramp and (red != 0.0 or lc):
            raise itf.InterfaceError(topic, 'section has no on-ramp: ramp_red_s and '
                                            'lc_advice must be 0', row=s.index,
                                     row_label='section')
        applied[s.index] = Actuators(limited, red, lc)
        out[s.index] = SectionCommand(
            speed_limit_kmh=limited if limited != now.speed_limit_kmh else None,
            ramp_red_s=red if s.has_onramp and red != now.ramp_red_s else None,
            lc_advice=lc if s.has_onramp and lc != now.lc_advice else None)
    ctopic = itf.CORRIDOR_COMMANDS.name
    up = _in_range(ctopic, None, 'upstream_speed_limit_kmh',
                   corridor['upstream_speed_limit_kmh'], SPEED_LIMIT_MIN_KMH, freeway_speed_kmh)
    inc = _flag(ctopic, None, 'incident_lc_advice', corridor['incident_lc_advice'])
    length = corridor['upstream_zone_length_m']
    if length < 0:
        raise itf.InterfaceError(ctopic, f'{length!r} is negative',
                                 field='upstream_zone_length_m')
    # the seam leaves an unchanged upstream limit alone
    commands = Commands(sections=out, incident_lc_advice=inc, upstream_speed_kmh=up,
                        upstream_length_m=length or None)
    return CheckedCommands(commands, applied, up, inc, tuple(notes))


def _failsafe_rows(sections: Sequence[SectionInfo], current: Mapping[int, Actuators],
                   freeway_speed_kmh: float, upstream_kmh: float
                   ) -> tuple[list[dict[str, float]], dict[str, float]]:
    """The fail-safe's (section rows, corridor row)."""
    rows = [dict(section=s.index, time_s=0.0,
                 speed_limit_kmh=rate_limited_kmh(
                     current.get(s.index, Actuators(freeway_speed_kmh)).speed_limit_kmh,
                     freeway_speed_kmh),
                 ramp_red_s=0.0, lc_advice=0.0) for s in sections]
    corridor = dict(time_s=0.0,
                    upstream_speed_limit_kmh=rate_limited_kmh(upstream_kmh, freeway_speed_kmh),
                    upstream_zone_length_m=0.0, incident_lc_advice=0.0)
    return rows, corridor


def failsafe_commands(sections: Sequence[SectionInfo], current: Mapping[int, Actuators],
                      freeway_speed_kmh: float, upstream_kmh: float) -> CheckedCommands:
    """The fail-safe: no VSL (limits back toward the freeway speed, +-10 km/h per cycle),
    meters off, LC advice off, upstream limit released."""
    rows, corridor = _failsafe_rows(sections, current, freeway_speed_kmh, upstream_kmh)
    return check_commands(rows, corridor, sections, current, freeway_speed_kmh, upstream_kmh)


def check_half(section_rows: Sequence[Mapping[str, float]] | None,
               corridor: Mapping[str, float] | None, sections: Sequence[SectionInfo],
               current: Mapping[int, Actuators], freeway_speed_kmh: float,
               upstream_kmh: float) -> None:
    """Check one of a cycle's two command messages on its own, as it arrives: the section
    rows (``corridor`` None) or the corridor row (``section_rows`` None), the other half
    taken from the fail-safe, which always passes.

    Raises:
        InterfaceError: As :func:`check_commands`, for the half given.
    """
    rows, row = _failsafe_rows(sections, current, freeway_speed_kmh, upstream_kmh)
    check_commands(rows if section_rows is None else section_rows,
                   row if corridor is None else corridor, sections, current,
                   freeway_speed_kmh, upstream_kmh)


#: :data:`interfaces.METRICS`'s value of a metric that has none (T_t, stops and E of a run
#: in which no mainline trip was counted; w_o and w_a with no cycle to average): every
#: metric is >= 0, and a topic carries no NaN
NO_VALUE = -1.0
#: the fields of :data:`interfaces.METRICS` that can have no value
_METRIC_FIELDS = ('travel_time_min', 'stops', 'co2_g_veh_km', 'onramp_queue_m',
                  'arterial_queue_m')


def metrics_row(metrics, failsafe_cycles: int, rejected: int) -> dict[str, float]:
    """The row of :data:`interfaces.METRICS` of a ``RunMetrics`` (a NaN metric as
    :data:`NO_VALUE`)."""
    row = dict(travel_time_min=metrics.travel_time_min, stops=metrics.stops,
               co2_g_veh_km=metrics.co2_g_per_veh_km, onramp_queue_m=metrics.onramp_queue_m,
               arterial_queue_m=metrics.arterial_queue_m, trips=metrics.vehicles,
               failsafe_cycles=failsafe_cycles, rejected_commands=rejected)
    return {k: NO_VALUE if k in _METRIC_FIELDS and not math.isfinite(v) else v
            for k, v in row.items()}


def metrics_from_row(row: Mapping[str, float]) -> dict[str, float]:
    """A decoded :data:`interfaces.METRICS` row with :data:`NO_VALUE` back as NaN."""
    return {k: math.nan if k in _METRIC_FIELDS and v == NO_VALUE else v
            for k, v in row.items()}


def metrics_line(m: Mapping[str, float]) -> str:
    """One line of a run's metrics (a :func:`metrics_from_row` dict, or a result file's):
    ``T_t 10.21 min, stops 0.12, E 182.3 g/veh/km, w_o 1.0 m, w_a 20.6 m, N_v 491; 0
    fail-safe cycles, 0 rejected commands``, as the nodes and ``bringup`` print it."""
    return (f"T_t {m['travel_time_min']:.2f} min, stops {m['stops']:.2f}, "
            f"E {m['co2_g_veh_km']:.1f} g/veh/km, w_o {m['onramp_queue_m']:.1f} m, "
            f"w_a {m['arterial_queue_m']:.1f} m, N_v {m['trips']:.0f}; "
            f"{m['failsafe_cycles']:.0f} fail-safe cycles, "
            f"{m['rejected_commands']:.0f} rejected commands")
