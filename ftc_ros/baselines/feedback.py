"""Decentralized feedback-control baselines: ALINEA ramp metering, queue override, density VSL.

The paper's "decentralized feedback control" baseline (after Zhang and Ioannou) and ALINEA
alone: each section runs its own laws on its own readings; nothing is coordinated or learnt.
The pure laws (:func:`alinea_rate_veh_h`, :func:`queue_override_rate_veh_h`,
:func:`red_time_s`, :func:`vsl_target_kmh`, :func:`next_speed_limit_kmh`,
:func:`occupancy_percent`), their parameters (:class:`FeedbackConfig`) and the runner
controllers :class:`FeedbackController` and :class:`AlineaController`.  No ROS and no
simulator import.

Units: flow veh/h, density veh/km over the whole section, occupancy %, queue m (veh where
named ``_veh``), speed km/h, time s.  See docs/BASELINES.md.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math

from ftc_contracts.control import Commands, ControlLayout, SectionCommand
from ftc_contracts.readings import SectionReading
from ftc_ros.agent.mdp import (CONTROL_CYCLE_S, RM_GREEN_S, RM_RED_S, SPEED_LIMIT_MAX_KMH,
                               SPEED_LIMIT_MIN_KMH, SPEED_LIMIT_STEP_KMH)

#: Miles to km.
KM_PER_MILE = 1.609344
#: Zhang and Ioannou's design constants, converted: lambda, km/h.
ZHANG_LAMBDA_KMH = 70.0 * KM_PER_MILE
#: delta1, veh/km (whole section).
ZHANG_DELTA1_VEH_KM = 20.0 / KM_PER_MILE
#: delta2, veh/km (whole section).
ZHANG_DELTA2_VEH_KM = 5.0 / KM_PER_MILE

_SECONDS_PER_HOUR = 3600.0


@dataclass(frozen=True)
class FeedbackConfig:
    """Parameters of the feedback laws (the laws: docs/BASELINES.md).

    Only the critical density has no default: it is the density at capacity measured on our
    SUMO fundamental diagram, to be set from config, not a literature value.
    """

    #: Critical density per lane of our fundamental diagram, veh/km/lane: the VSL target
    #: (x open lanes) and, through :func:`occupancy_percent`, the ALINEA set-point.
    critical_density_veh_km_lane: float
    #: ALINEA occupancy set-point o_set, %; None: occupancy_percent of the critical density.
    occupancy_setpoint_percent: float | None = None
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
    #: Effective length of :func:`occupancy_percent`: vehicle length + gap, m.
    vehicle_length_m: float = 5.0
    occupancy_gap_m: float = 2.5
    #: VSL law: lambda (km/h), delta1 and delta2 (veh/km, whole section).
    vsl_gain_kmh: float = ZHANG_LAMBDA_KMH
    vsl_band_veh_km: float = ZHANG_DELTA1_VEH_KM
    vsl_margin_veh_km: float = ZHANG_DELTA2_VEH_KM
    #: VSL grid and the largest change per cycle, km/h.
    speed_min_kmh: float = SPEED_LIMIT_MIN_KMH
    speed_max_kmh: float = SPEED_LIMIT_MAX_KMH
    speed_step_kmh: float = SPEED_LIMIT_STEP_KMH
    speed_max_change_kmh: float = SPEED_LIMIT_STEP_KMH
    #: Density fed back to section i's limit: 'downstream' (section i + 1) or 'own'.
    vsl_density: str = 'downstream'

    def __post_init__(self):
        positive = ('critical_density_veh_km_lane', 'alinea_gain_veh_h_per_percent',
                    'rate_min_veh_h', 'rate_max_veh_h', 'meter_green_s', 'queue_max_m',
                    'jam_spacing_m', 'control_period_s', 'vehicle_length_m', 'vsl_gain_kmh',
                    'vsl_band_veh_km', 'speed_min_kmh', 'speed_step_kmh',
                    'speed_max_change_kmh')
        for name in positive:
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f'FeedbackConfig.{name} must be finite and > 0, got {value!r}')
        for name in ('red_max_s', 'occupancy_gap_m', 'vsl_margin_veh_km'):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f'FeedbackConfig.{name} must be finite and >= 0, got {value!r}')
        if self.occupancy_setpoint_percent is not None and not (
                0 < self.occupancy_setpoint_percent < 100):
            raise ValueError('FeedbackConfig.occupancy_setpoint_percent must be in (0, 100), '
                             f'got {self.occupancy_setpoint_percent!r}')
        if self.rate_min_veh_h >= self.rate_max_veh_h:
            raise ValueError('FeedbackConfig: rate_min_veh_h must be < rate_max_veh_h')
        if self.speed_min_kmh > self.speed_max_kmh:
            raise ValueError('FeedbackConfig: speed_min_kmh must be <= speed_max_kmh')
        if self.vsl_density not in ('downstream', 'own'):
            raise ValueError(f"FeedbackConfig.vsl_density must be 'downstream' or 'own', "
                             f'got {self.vsl_density!r}')

    @property
    def effective_length_m(self) -> float:
        """Vehicle length + gap of :func:`occupancy_percent`, m."""
        return self.vehicle_length_m + self.occupancy_gap_m

    def setpoint_percent(self) -> float:
        """ALINEA set-point o_set, %: the configured one, or that of the critical density."""
        if self.occupancy_setpoint_percent is not None:
            return float(self.occupancy_setpoint_percent)
        return occupancy_percent(self.critical_density_veh_km_lane, 1, self.vehicle_length_m,
                                 self.occupancy_gap_m)


# -- Pure laws ----------------------------------------------------------------------------

def occupancy_percent(density_veh_km: float, lanes: int, vehicle_length_m: float = 5.0,
                      min_gap_m: float = 2.5) -> float:
    """Occupancy-equivalent of a density, %: density per lane x (vehicle length + gap).

    Args:
        density_veh_km: Density over all ``lanes``, veh/km.
        lanes: Lanes the density is spread over (> 0).
        vehicle_length_m, min_gap_m: The effective length is their sum, m (7.5 m: 100 % is
            the jam density 133 veh/km/lane); see docs/BASELINES.md for the choice.
    """
    if lanes <= 0:
        raise ValueError(f'lanes must be > 0, got {lanes!r}')
    return 100.0 * (density_veh_km / lanes) * (vehicle_length_m + min_gap_m) / 1000.0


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

    def rate_of(x: float) -> float:
        return off_rate_veh_h if x <= 0 else _SECONDS_PER_HOUR / (green_s + x)

    return min(sorted(red_set_s), key=lambda x: abs(rate_of(x) - rate_veh_h))


def snap_to_grid_kmh(speed_kmh: float, low_kmh: float = SPEED_LIMIT_MIN_KMH,
                     high_kmh: float = SPEED_LIMIT_MAX_KMH,
                     step_kmh: float = SPEED_LIMIT_STEP_KMH) -> float:
    """Nearest speed on the grid low, low + step, ..., high, km/h (ties up; NaN -> high)."""
    if not math.isfinite(speed_kmh):
        return high_kmh
    steps = math.floor((clamp(speed_kmh, low_kmh, high_kmh) - low_kmh) / step_kmh + 0.5)
    return min(high_kmh, low_kmh + steps * step_kmh)


def vsl_target_kmh(density_veh_km: float, target_density_veh_km: float, *,
                   gain_kmh: float = ZHANG_LAMBDA_KMH, band_veh_km: float = ZHANG_DELTA1_VEH_KM,
                   margin_veh_km: float = ZHANG_DELTA2_VEH_KM,
                   speed_max_kmh: float = SPEED_LIMIT_MAX_KMH) -> float:
    """Desired limit ``v_max - lambda max(0, rho - rho* + delta2) / delta1``, km/h (unclamped).

    Densities whole section, veh/km; lambda km/h; delta1 (band), delta2 (margin) veh/km.
    """
    excess = max(0.0, density_veh_km - target_density_veh_km + margin_veh_km)
    return speed_max_kmh - gain_kmh * excess / band_veh_km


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

    Commands only ``ramp_red_s`` (sections with an on-ramp); the limits, the LC advice and
    the incident advice are left alone.  Per-section memory: the last commanded rate and the
    last queue (for the arrival estimate).
    """

    name = 'alinea'

    def __init__(self, config: FeedbackConfig):
        self.config = config
        self._lanes: dict[int, int] = {}
        self._onramp: dict[int, bool] = {}
        self._warmup_s = 0.0
        self._ramps: dict[int, _RampState] = {}

    def reset(self, layout: ControlLayout) -> None:
        """Start a run: the sections (on-ramps, lanes) and the warm-up; forgets the rates."""
        self._onramp = {s.index: s.has_onramp for s in layout.sections}
        self._lanes = {s.index: s.lanes for s in layout.sections}
        self._warmup_s = layout.warmup_s
        self._ramps = {i: _RampState(self.config.rate_max_veh_h)
                       for i, on in self._onramp.items() if on}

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
        o_out = occupancy_percent(reading.density_veh_km, self._lanes[reading.index],
                                  c.vehicle_length_m, c.occupancy_gap_m)
        rate = alinea_rate_veh_h(ramp.rate_veh_h, o_out, c.setpoint_percent(),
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
        return Commands(sections=commands) if active else Commands()


class FeedbackController(AlineaController):
    """Runner controller: the decentralized feedback baseline (VSL + RM + incident LC).

    Per section: the density-feedback limit, ALINEA with the queue override where there is an
    on-ramp (merge LC advice held off there), and the incident LC advice while a lane is
    closed.  Per-section memory: the ramp state and the last commanded limit (starting from
    the reading's limit on the grid).
    """

    name = 'feedback'

    def __init__(self, config: FeedbackConfig):
        super().__init__(config)
        self._limits: dict[int, float] = {}

    def reset(self, layout: ControlLayout) -> None:
        super().reset(layout)
        self._limits = {}

    def _bottleneck(self, reading: SectionReading,
                    by_index: Mapping[int, SectionReading]) -> SectionReading:
        if self.config.vsl_density == 'downstream':
            return by_index.get(reading.index + 1, reading)
        return reading

    def _limit(self, reading: SectionReading, by_index: Mapping[int, SectionReading]) -> float:
        c = self.config
        b = self._bottleneck(reading, by_index)
        target = target_density_veh_km(c.critical_density_veh_km_lane, self._lanes[b.index],
                                       b.closed_lanes)
        desired = vsl_target_kmh(b.density_veh_km, target, gain_kmh=c.vsl_gain_kmh,
                                 band_veh_km=c.vsl_band_veh_km,
                                 margin_veh_km=c.vsl_margin_veh_km,
                                 speed_max_kmh=c.speed_max_kmh)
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
        return Commands(sections=commands, incident_lc_advice=incident_lc_advice(sections))
