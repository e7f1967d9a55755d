"""Decentralized feedback-control baselines: ALINEA ramp metering, queue override, density VSL.

The paper's "decentralized feedback control" baseline (after Zhang and Ioannou) and ALINEA
alone: each section runs its own laws on its own readings and those of the section
downstream; nothing is coordinated or learnt.  The pure laws (:func:`alinea_rate_veh_h`,
:func:`queue_override_rate_veh_h`, :func:`red_time_s`, :func:`rate_for_red_veh_h`,
:func:`bottleneck_discharge_veh_h`, :func:`recovering`, :func:`desired_inflow_veh_h`,
:func:`speed_for_flow_kmh`, :func:`next_speed_limit_kmh`), their parameters
(:class:`FeedbackConfig`) and the runner controllers :class:`FeedbackController` and
:class:`AlineaController`.  No ROS and no simulator import.

Units: flow veh/h, density veh/km over all lanes of a section (veh/km/lane where named
``_lane``), occupancy %, queue m (veh where named ``_veh``), speed km/h, time s.  See
docs/BASELINES.md.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math

from ftc_contracts.control import Commands, ControlLayout, SectionCommand
from ftc_contracts.readings import SectionReading
from ftc_ros.agent.config import AgentConfig
from ftc_ros.agent.mdp import (CONTROL_CYCLE_S, RM_GREEN_S, RM_RED_S, SPEED_LIMIT_MAX_KMH,
                               SPEED_LIMIT_MIN_KMH, SPEED_LIMIT_STEP_KMH)
from ftc_ros.agent.upstream_vsl import UpstreamVslConfig

#: Miles to km.
KM_PER_MILE = 1.609344
#: Lanes of Zhang's example network (C = 6,500 veh/h, rho_j = 425 veh/mi: 3 lanes at
#: 2,167 veh/h/lane and 142 veh/mi/lane; docs/BASELINES.md).
ZHANG_EXAMPLE_LANES = 3
#: Zhang and Ioannou's design constants, converted: lambda (veh/h of flow per veh/km of
#: density error, i.e. km/h; the same per lane as over all lanes).
ZHANG_LAMBDA_KMH = 70.0 * KM_PER_MILE
#: delta1, veh/km/lane (20 veh/mi over the example's 3 lanes).
ZHANG_DELTA1_VEH_KM_LANE = 20.0 / KM_PER_MILE / ZHANG_EXAMPLE_LANES
#: delta2, veh/km/lane (5 veh/mi over the example's 3 lanes).
ZHANG_DELTA2_VEH_KM_LANE = 5.0 / KM_PER_MILE / ZHANG_EXAMPLE_LANES

_SECONDS_PER_HOUR = 3600.0


@dataclass(frozen=True)
class FeedbackConfig:
    """Parameters of the feedback laws (the laws: docs/BASELINES.md).

    The critical density and the ALINEA set-point have no default: both are measured on our
    SUMO network (``measure_fd``) and set from config.  The bottleneck capacities, the
    capacity drop, the free-flow speed and the triangular fundamental diagram (w, rho_j)
    default to those of :class:`ftc_ros.agent.config.AgentConfig`;
    :func:`ftc_ros.baselines.feedback_config.load_feedback_config` reads them from
    ``config/agent.yaml``.
    """

    #: Critical density per lane of our fundamental diagram, veh/km/lane: x the open lanes,
    #: the density rho_c at which a section discharges its capacity (the VSL's rho*).
    critical_density_veh_km_lane: float
    #: ALINEA occupancy set-point o_set, % (the merge detectors' critical occupancy).
    occupancy_setpoint_percent: float
    #: ALINEA gain K_R, veh/h per % occupancy.
    alinea_gain_veh_h_per_percent: float = 70.0
    #: Metering-rate range, veh/h: the rates of the 6 s and 0 s reds.
    rate_min_veh_h: float = 400.0
    rate_max_veh_h: float = 1800.0
    #: Fixed meter green, s, and the longest red, s.
    meter_green_s: float = RM_GREEN_S
    red_max_s: float = 6.0
    #: Snap the red to the paper's set {0, 0.5, 1, 1.5, 2, 3, 4, 6} s.
    snap_red: bool = True
    #: Queue override on/off; w_max as a queue length, m (the 400 m on-ramp storage).
    queue_override: bool = True
    queue_max_m: float = 400.0
    #: Jam spacing turning a queue in m into vehicles, m/veh.
    jam_spacing_m: float = 7.5
    #: Control period T, s.
    control_period_s: float = CONTROL_CYCLE_S
    #: VSL law: lambda, km/h (veh/h per veh/km); delta1 and delta2, veh/km/lane.
    vsl_gain_kmh: float = ZHANG_LAMBDA_KMH
    vsl_delta1_veh_km_lane: float = ZHANG_DELTA1_VEH_KM_LANE
    vsl_delta2_veh_km_lane: float = ZHANG_DELTA2_VEH_KM_LANE
    #: Bottleneck capacity C_b, veh/h over all lanes: no lane closed, a lane closed.
    capacity_no_incident_veh_h: float = AgentConfig.capacity_no_incident_veh_h
    capacity_incident_veh_h: float = AgentConfig.capacity_incident_veh_h
    #: Capacity-drop factor eps0 in (0, 1).
    capacity_drop_factor: float = AgentConfig.capacity_drop_factor
    #: Free-flow speed v_f, km/h: the bottleneck's free-flow branch v_f rho.
    free_flow_speed_kmh: float = AgentConfig.free_flow_speed_kmh
    #: Triangular fundamental diagram: backward wave speed w, km/h, jam density, veh/km/lane.
    backward_wave_speed_kmh: float = UpstreamVslConfig.backward_wave_speed_kmh
    jam_density_veh_km_lane: float = UpstreamVslConfig.jam_density_veh_km_lane
    #: VSL grid and the largest change per cycle, km/h.
    speed_min_kmh: float = SPEED_LIMIT_MIN_KMH
    speed_max_kmh: float = SPEED_LIMIT_MAX_KMH
    speed_step_kmh: float = SPEED_LIMIT_STEP_KMH
    speed_max_change_kmh: float = SPEED_LIMIT_STEP_KMH

    def __post_init__(self):
        positive = ('critical_density_veh_km_lane', 'alinea_gain_veh_h_per_percent',
                    'rate_min_veh_h', 'rate_max_veh_h', 'meter_green_s', 'queue_max_m',
                    'jam_spacing_m', 'control_period_s', 'vsl_gain_kmh',
                    'vsl_delta1_veh_km_lane', 'capacity_no_incident_veh_h',
                    'capacity_incident_veh_h', 'free_flow_speed_kmh',
                    'backward_wave_speed_kmh', 'jam_density_veh_km_lane', 'speed_min_kmh',
                    'speed_step_kmh', 'speed_max_change_kmh')
        for name in positive:
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f'FeedbackConfig.{name} must be finite and > 0, got {value!r}')
        for name in ('red_max_s', 'vsl_delta2_veh_km_lane'):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f'FeedbackConfig.{name} must be finite and >= 0, got {value!r}')
        if not 0 < self.occupancy_setpoint_percent < 100:
            raise ValueError('FeedbackConfig.occupancy_setpoint_percent must be in (0, 100), '
                             f'got {self.occupancy_setpoint_percent!r}')
        if not 0 < self.capacity_drop_factor < 1:
            raise ValueError('FeedbackConfig.capacity_drop_factor must be in (0, 1), '
                             f'got {self.capacity_drop_factor!r}')
        if self.rate_min_veh_h >= self.rate_max_veh_h:
            raise ValueError('FeedbackConfig: rate_min_veh_h must be < rate_max_veh_h')
        if self.speed_min_kmh > self.speed_max_kmh:
            raise ValueError('FeedbackConfig: speed_min_kmh must be <= speed_max_kmh')
        if self.vsl_delta2_veh_km_lane >= self.vsl_delta1_veh_km_lane:
            raise ValueError('FeedbackConfig: vsl_delta2_veh_km_lane must be below '
                             'vsl_delta1_veh_km_lane (the recovery ends before its target)')
        if self.critical_density_veh_km_lane >= self.jam_density_veh_km_lane:
            raise ValueError('FeedbackConfig: critical_density_veh_km_lane must be below '
                             'jam_density_veh_km_lane')

    def bottleneck_capacity_veh_h(self, closed_lanes: int) -> float:
        """C_b of a section with ``closed_lanes`` closed lanes, veh/h."""
        return self.capacity_incident_veh_h if closed_lanes > 0 \
            else self.capacity_no_incident_veh_h


# -- Pure laws ----------------------------------------------------------------------------

def clamp(value: float, low: float, high: float) -> float:
    """``value`` limited to [low, high]."""
    return min(high, max(low, value))


def alinea_rate_veh_h(previous_rate_veh_h: float, occupancy_out_percent: float,
                      setpoint_percent: float, gain_veh_h_per_percent: float = 70.0,
                      rate_min_veh_h: float = 400.0, rate_max_veh_h: float = 1800.0) -> float:
    """ALINEA: r(k) = r(k-1) + K_R (o_set - o_out(k)), clamped to [r_min, r_max], veh/h."""
    rate = previous_rate_veh_h + gain_veh_h_per_percent * (setpoint_percent
                                                            - occupancy_out_percent)
    return clamp(rate, rate_min_veh_h, rate_max_veh_h)


def queue_vehicles(queue_m: float, jam_spacing_m: float = 7.5) -> float:
    """Queue length in m as vehicles, at ``jam_spacing_m`` m/veh."""
    return max(0.0, queue_m) / jam_spacing_m


def ramp_arrivals_veh_h(metered_flow_veh_h: float, queue_veh: float,
                        previous_queue_veh: float | None, period_s: float) -> float:
    """Arrival flow d(k-1) at the on-ramp, veh/h, by conservation over the ramp.

    ``d = r_meas + (w(k) - w(k-1)) / T`` (not below 0); ``r_meas`` when there is no previous
    queue reading.  Queues in veh, T in s.
    """
    if previous_queue_veh is None:
        return max(0.0, metered_flow_veh_h)
    growth = (queue_veh - previous_queue_veh) * _SECONDS_PER_HOUR / period_s
    return max(0.0, metered_flow_veh_h + growth)


def queue_override_rate_veh_h(queue_veh: float, queue_max_veh: float,
                              arrivals_veh_h: float, period_s: float) -> float:
    """Smaragdis-Papageorgiou: r_w(k) = -(1/T) [w_max - w(k)] + d(k-1), veh/h.

    The metering rate at which the queue reaches w_max at the end of the next cycle; the
    final rate is ``max(r_ALINEA, r_w)`` (then clamped).  Queues in veh, T in s, d in veh/h.
    May be negative (plenty of storage left: no override).
    """
    return arrivals_veh_h - (queue_max_veh - queue_veh) * _SECONDS_PER_HOUR / period_s


def red_time_s(rate_veh_h: float, green_s: float = RM_GREEN_S, red_max_s: float = 6.0, *,
               snap: bool = False, red_set_s: Sequence[float] = RM_RED_S,
               off_rate_veh_h: float = 1800.0) -> float:
    """Meter red time for a rate, s: ``3600 / r - green``, clamped to [0, red_max].

    One vehicle per green, so the rate is 3600 / (green + red).  Every r >= 3600 / green
    (1200 veh/h with the 3 s green), and so r >= 1800 veh/h, gives red 0: the meter is off
    and the ramp discharges at its saturation flow ``off_rate_veh_h`` (the fixed green cannot
    meter between 1200 and 1800 veh/h).  With ``snap``: the red of ``red_set_s`` whose rate
    is nearest to r, the rate of red 0 being ``off_rate_veh_h`` (the paper's table: 1800,
    1029, 900, 800, 720, 600, 514, 400 veh/h); ties go to the higher rate (shorter red).
    """
    if not rate_veh_h > 0:
        raise ValueError(f'metering rate must be > 0 veh/h, got {rate_veh_h!r}')
    red = clamp(_SECONDS_PER_HOUR / rate_veh_h - green_s, 0.0, red_max_s)
    if not snap:
        return red

    return min(sorted(red_set_s),
               key=lambda x: abs(rate_for_red_veh_h(x, green_s, off_rate_veh_h) - rate_veh_h))


def rate_for_red_veh_h(red_s: float, green_s: float = RM_GREEN_S,
                       off_rate_veh_h: float = 1800.0) -> float:
    """Metering rate of a red time, veh/h: ``3600 / (green + red)``; red 0 (meter off)
    gives the ramp's saturation flow ``off_rate_veh_h``.  The inverse of :func:`red_time_s`."""
    return off_rate_veh_h if red_s <= 0 else _SECONDS_PER_HOUR / (green_s + red_s)


def snap_to_grid_kmh(speed_kmh: float, low_kmh: float = SPEED_LIMIT_MIN_KMH,
                     high_kmh: float = SPEED_LIMIT_MAX_KMH,
                     step_kmh: float = SPEED_LIMIT_STEP_KMH) -> float:
    """Nearest speed on the grid low, low + step, ..., high, km/h (ties up; NaN -> high)."""
    if not math.isfinite(speed_kmh):
        return high_kmh
    steps = math.floor((clamp(speed_kmh, low_kmh, high_kmh) - low_kmh) / step_kmh + 0.5)
    return min(high_kmh, low_kmh + steps * step_kmh)


def bottleneck_discharge_veh_h(density_veh_km: float, critical_density_veh_km: float,
                               capacity_veh_h: float, capacity_drop_factor: float,
                               free_flow_speed_kmh: float) -> float:
    """Discharge of a bottleneck section in Zhang and Ioannou's model, veh/h.

    ``min(v_f rho, C_b)`` up to the critical density rho_c, ``(1 - eps0) C_b`` beyond it
    (the capacity has dropped).  In Zhang's triangular diagram rho_c = C_b / v_f, so the
    first branch is v_f rho; ours is measured and lies above C_b / v_f, so the flow is C_b
    between the two.  Densities veh/km over the same lanes, C_b veh/h, v_f km/h.
    """
    if density_veh_km <= critical_density_veh_km:
        return min(free_flow_speed_kmh * max(0.0, density_veh_km), capacity_veh_h)
    return (1.0 - capacity_drop_factor) * capacity_veh_h


def recovering(was_recovering: bool, density_veh_km: float, critical_density_veh_km: float,
               delta2_veh_km: float) -> bool:
    """The switching logic: whether the bottleneck is in its recovery mode this cycle.

    It enters recovery when its density exceeds rho_c (the capacity has dropped) and leaves
    it once the density is below ``rho_c - delta2``.  Densities veh/km.
    """
    if density_veh_km > critical_density_veh_km:
        return True
    return was_recovering and density_veh_km >= critical_density_veh_km - delta2_veh_km


def desired_inflow_veh_h(discharge_veh_h: float, net_ramp_veh_h: float,
                         density_veh_km: float, target_density_veh_km: float, *,
                         gain_kmh: float, delta1_veh_km: float, recovery: bool) -> float:
    """Mainline flow into the bottleneck section that the upstream limit should let pass.

    ``q = q_b - (r_b - s_b) - lambda (rho_b - rho*_b + delta1 [recovery])``, veh/h: by
    conservation ``L_b d rho_b / dt = q + r_b - s_b - q_b = -lambda (rho_b - rho*_b)``, so
    the density tends to rho*_b (to ``rho*_b - delta1`` while recovering).  ``q_b`` from
    :func:`bottleneck_discharge_veh_h`, ``net_ramp_veh_h`` = on-ramp minus off-ramp flow of
    the bottleneck section; lambda km/h, densities veh/km.  May be negative (unclamped).
    """
    error = density_veh_km - target_density_veh_km + (delta1_veh_km if recovery else 0.0)
    return discharge_veh_h - net_ramp_veh_h - gain_kmh * error


def speed_for_flow_kmh(flow_veh_h: float, density_veh_km: float, *,
                       backward_wave_speed_kmh: float, jam_density_veh_km: float) -> float:
    """The speed limit at which a section of density rho sends ``flow`` veh/h, km/h.

    Under a limit v the triangular fundamental diagram ``min(v rho, w (rho_j - rho))``
    sends ``min(v rho, v w rho_j / (v + w))`` (its free-flow branch, up to the capacity at
    v); both grow with v, so the limit is ``max(q / rho, w q / (w rho_j - q))``: q / rho
    in free flow, Yuan and Ioannou's v0 = w q / (w rho_j - q) for a queued section.
    Returns 0 for q <= 0 and ``inf`` when no finite limit holds the flow to q (rho = 0,
    or ``q >= w rho_j``).  Unclamped; densities veh/km over the section's lanes.
    """
    if flow_veh_h <= 0:
        return 0.0
    wave_capacity = backward_wave_speed_kmh * jam_density_veh_km
    if density_veh_km <= 0 or flow_veh_h >= wave_capacity:
        return math.inf
    return max(flow_veh_h / density_veh_km,
               backward_wave_speed_kmh * flow_veh_h / (wave_capacity - flow_veh_h))


def next_speed_limit_kmh(previous_kmh: float, desired_kmh: float, *,
                         low_kmh: float = SPEED_LIMIT_MIN_KMH,
                         high_kmh: float = SPEED_LIMIT_MAX_KMH,
                         step_kmh: float = SPEED_LIMIT_STEP_KMH,
                         max_change_kmh: float = SPEED_LIMIT_STEP_KMH) -> float:
    """Limit for the next cycle, km/h: ``desired`` on the grid, at most ``max_change`` away.

    ``previous`` is first put on the grid; the result stays on it when ``max_change`` is a
    multiple of ``step``.
    """
    prev = snap_to_grid_kmh(previous_kmh, low_kmh, high_kmh, step_kmh)
    want = snap_to_grid_kmh(desired_kmh, low_kmh, high_kmh, step_kmh)
    return clamp(prev + clamp(want - prev, -max_change_kmh, max_change_kmh), low_kmh, high_kmh)


def target_density_veh_km(critical_density_veh_km_lane: float, lanes: int,
                          closed_lanes: int) -> float:
    """rho* of a section, veh/km over all lanes: critical density per lane x open lanes."""
    return critical_density_veh_km_lane * max(0, lanes - closed_lanes)


def incident_lc_advice(sections: Sequence[SectionReading]) -> bool:
    """LC advice for the closed lane upstream of the incident: on while any lane is closed."""
    return any(r.closed_lanes > 0 for r in sections)


# -- Controllers --------------------------------------------------------------------------

@dataclass
class _RampState:
    rate_veh_h: float
    queue_veh: float | None = None


class AlineaController:
    """Runner controller: ALINEA with the queue override at every metered on-ramp.

    o_out is the occupancy of the detectors just downstream of the merge
    (``SectionReading.merge_occupancy_pct``), o_set the configured set-point.  Commands only
    ``ramp_red_s`` (sections with an on-ramp); the limits, the LC advice and the incident
    advice are left alone.  Per-section memory: the last commanded rate and the last queue
    (for the arrival estimate).
    """

    name = 'alinea'

    def __init__(self, config: FeedbackConfig):
        self.config = config
        self._lanes: dict[int, int] = {}
        self._onramp: dict[int, bool] = {}
        self._warmup_s = 0.0
        self._ramps: dict[int, _RampState] = {}
        self._issued: dict[int, SectionCommand] = {}

    def reset(self, layout: ControlLayout) -> None:
        """Start a run: the sections (on-ramps, lanes) and the warm-up; forgets the rates."""
        self._onramp = {s.index: s.has_onramp for s in layout.sections}
        self._lanes = {s.index: s.lanes for s in layout.sections}
        self._warmup_s = layout.warmup_s
        self._ramps = {i: _RampState(self.config.rate_max_veh_h)
                       for i, on in self._onramp.items() if on}
        self._issued = {}

    def follow(self, index: int, command: SectionCommand) -> None:
        """Take ``command`` as what section ``index`` was given this cycle (bumpless
        transfer for a controller that uses the law as its fallback).  Where its red differs
        from the law's own red of the last :meth:`act`, ALINEA's r(k-1) is the rate of that
        red; where it is the law's, the law keeps its own rate (between the snapped reds)."""
        own = self._issued.get(index, SectionCommand())
        ramp = self._ramps.get(index)
        if ramp is not None and command.ramp_red_s is not None \
                and command.ramp_red_s != own.ramp_red_s:
            ramp.rate_veh_h = rate_for_red_veh_h(float(command.ramp_red_s),
                                                 self.config.meter_green_s,
                                                 self.config.rate_max_veh_h)

    def rate_veh_h(self, index: int) -> float:
        """The rate last commanded at section ``index``'s on-ramp, veh/h."""
        return self._ramps[index].rate_veh_h

    def _check(self, sections: Sequence[SectionReading]) -> None:
        for r in sections:
            if r.index not in self._onramp:
                raise ValueError(f'section {r.index} is not in the layout given to reset()')

    def _meter(self, reading: SectionReading, active: bool) -> float | None:
        """Update section ``reading.index``'s ramp; its red time, s (None: no on-ramp)."""
        ramp = self._ramps.get(reading.index)
        if ramp is None:
            return None
        c = self.config
        w = queue_vehicles(reading.onramp_queue_m, c.jam_spacing_m)
        arrivals = ramp_arrivals_veh_h(reading.onramp_flow_veh_h, w, ramp.queue_veh,
                                       c.control_period_s)
        ramp.queue_veh = w
        if not active:
            return None
        rate = alinea_rate_veh_h(ramp.rate_veh_h, reading.merge_occupancy_pct,
                                 c.occupancy_setpoint_percent,
                                 c.alinea_gain_veh_h_per_percent, c.rate_min_veh_h,
                                 c.rate_max_veh_h)
        if c.queue_override:
            w_max = queue_vehicles(c.queue_max_m, c.jam_spacing_m)
            rate = max(rate, queue_override_rate_veh_h(w, w_max, arrivals, c.control_period_s))
        rate = clamp(rate, c.rate_min_veh_h, c.rate_max_veh_h)
        ramp.rate_veh_h = rate
        return red_time_s(rate, c.meter_green_s, c.red_max_s, snap=c.snap_red,
                          off_rate_veh_h=c.rate_max_veh_h)

    def act(self, time_s: float, sections: Sequence[SectionReading], intersections=(),
            signals=()) -> Commands:
        """Red times for the next cycle from the readings of the one that ended at time_s."""
        self._check(sections)
        active = time_s + 1e-9 >= self._warmup_s
        commands = {}
        for reading in sections:
            red = self._meter(reading, active)
            if red is not None:
                commands[reading.index] = SectionCommand(ramp_red_s=red)
        self._issued = commands if active else {}
        return Commands(sections=commands) if active else Commands()


class FeedbackController(AlineaController):
    """Runner controller: the decentralized feedback baseline (VSL + RM + incident LC).

    Per section i: Zhang and Ioannou's density regulation of the section downstream, b,
    through i's limit (the last section, with none downstream, keeps the top limit); ALINEA
    with the queue override where there is an on-ramp (merge LC advice held off there); the
    incident LC advice while a lane is closed.  Per-section memory: the ramp state, the
    last commanded limit (starting from the reading's limit on the grid) and whether the
    section is in its recovery mode (:func:`recovering`).
    """

    name = 'feedback'

    def __init__(self, config: FeedbackConfig):
        super().__init__(config)
        self._downstream: dict[int, int] = {}
        self._limits: dict[int, float] = {}
        self._recovering: dict[int, bool] = {}

    def reset(self, layout: ControlLayout) -> None:
        super().reset(layout)
        order = [s.index for s in layout.sections]
        self._downstream = dict(zip(order, order[1:]))
        self._limits = {}
        self._recovering = {}

    def follow(self, index: int, command: SectionCommand) -> None:
        """As :meth:`AlineaController.follow`, and where the limit differs from the law's
        own limit of the last :meth:`act`, the next limit starts from it."""
        own = self._issued.get(index, SectionCommand())
        if command.speed_limit_kmh is not None \
                and command.speed_limit_kmh != own.speed_limit_kmh:
            self._limits[index] = float(command.speed_limit_kmh)
        super().follow(index, command)

    def in_recovery(self, index: int) -> bool:
        """Whether section ``index`` was in its recovery mode at the last cycle."""
        return self._recovering.get(index, False)

    def desired_speed_kmh(self, reading: SectionReading,
                          by_index: Mapping[int, SectionReading]) -> float:
        """The law's limit for section ``reading.index``, km/h, unclamped (updates the
        downstream section's mode); the top limit when there is no downstream reading."""
        c = self.config
        b = by_index.get(self._downstream.get(reading.index))
        if b is None:
            return c.speed_max_kmh
        open_b = max(1, self._lanes[b.index] - b.closed_lanes)
        rho_c = target_density_veh_km(c.critical_density_veh_km_lane, self._lanes[b.index],
                                      b.closed_lanes)
        capacity = c.bottleneck_capacity_veh_h(b.closed_lanes)
        mode = recovering(self._recovering.get(b.index, False), b.density_veh_km, rho_c,
                          c.vsl_delta2_veh_km_lane * open_b)
        self._recovering[b.index] = mode
        discharge = bottleneck_discharge_veh_h(b.density_veh_km, rho_c, capacity,
                                               c.capacity_drop_factor, c.free_flow_speed_kmh)
        inflow = desired_inflow_veh_h(discharge, b.onramp_flow_veh_h - b.offramp_flow_veh_h,
                                      b.density_veh_km, rho_c, gain_kmh=c.vsl_gain_kmh,
                                      delta1_veh_km=c.vsl_delta1_veh_km_lane * open_b,
                                      recovery=mode)
        open_i = max(1, self._lanes[reading.index] - reading.closed_lanes)
        return speed_for_flow_kmh(inflow, reading.density_veh_km,
                                  backward_wave_speed_kmh=c.backward_wave_speed_kmh,
                                  jam_density_veh_km=c.jam_density_veh_km_lane * open_i)

    def _limit(self, reading: SectionReading, by_index: Mapping[int, SectionReading]) -> float:
        c = self.config
        desired = self.desired_speed_kmh(reading, by_index)
        previous = self._limits.get(reading.index, float(reading.speed_limit_kmh))
        limit = next_speed_limit_kmh(previous, desired, low_kmh=c.speed_min_kmh,
                                     high_kmh=c.speed_max_kmh, step_kmh=c.speed_step_kmh,
                                     max_change_kmh=c.speed_max_change_kmh)
        self._limits[reading.index] = limit
        return limit

    def act(self, time_s: float, sections: Sequence[SectionReading], intersections=(),
            signals=()) -> Commands:
        """Commands for the next cycle from the readings of the one that ended at time_s."""
        self._check(sections)
        active = time_s + 1e-9 >= self._warmup_s
        by_index = {r.index: r for r in sections}
        commands = {}
        for reading in sections:
            red = self._meter(reading, active)
            if not active:
                continue
            has_ramp = self._onramp[reading.index]
            commands[reading.index] = SectionCommand(
                speed_limit_kmh=self._limit(reading, by_index), ramp_red_s=red,
                lc_advice=False if has_ramp else None)
        if not active:
            return Commands()
        self._issued = commands
        return Commands(sections=commands, incident_lc_advice=incident_lc_advice(sections))
