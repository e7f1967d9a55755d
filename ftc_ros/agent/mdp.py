"""MDP of the freeway traffic control (FTC) agent: observation, state, actions, reward.

Yuan and Ioannou, section "Freeway Traffic Control Agent".  One step is one 30 s control
cycle (``CONTROL_CYCLE_S``) of freeway section i with its adjacent intersection k.  Offers
:class:`SectionObservation` and its binning (:class:`DiscretisationSpec`, eq.
``eq:state_discre_FTC``), n_p from the next cycle's greens (:func:`dominant_phase_ahead`),
the 48 joint actions (:data:`ACTIONS`, :func:`available_actions`, :func:`apply_vsl`) and
the reward (:func:`reward`, :func:`desired_density`, eq. ``eq:QLreward``).  Pure module:
plain data in, plain data out; no ROS and no simulator.

Units: density veh/km (whole section), flows and demands veh/h, queue m, speed km/h, red
time s; the reward lies in [0, 1].  See docs/AGENT.md ("State", "Actions", "Reward").
"""
from __future__ import annotations

from bisect import bisect_right
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
import math
import numbers
from typing import Any

# The actuator ranges are the controller contract's (the agent, the baselines and the
# command checks share them).
from ftc_contracts.control import (CONTROL_CYCLE_S, RM_GREEN_S, RM_RED_S,  # noqa: F401
                                   SPEED_LIMIT_MAX_KMH, SPEED_LIMIT_MIN_KMH, SPEED_LIMIT_STEP_KMH)

# -- Constants --------------------------------------------------------------------------

#: VSL changes per cycle, km/h; hold first so that action index 0 means "no control".
VSL_CHANGES_KMH: tuple[int, ...] = (0, -10, 10)

#: On-ramp flow rates for ``RM_RED_S``, veh/h, as printed in the paper.
RM_RATES_VEH_H: tuple[float, ...] = (1800.0, 1029.0, 900.0, 800.0, 720.0, 600.0, 514.0, 400.0)

#: Lane-change advice upstream of the on-ramp merge: off, on.
LC_OPTIONS: tuple[bool, ...] = (False, True)

#: Factor on the bottleneck capacity in the desired density (paper: 0.95).
DESIRED_CAPACITY_FACTOR = 0.95

#: Values of the categorical state variables.
CLOSED_LANES_VALUES: tuple[int, ...] = (0, 1)
PHASE_VALUES: tuple[int, ...] = (1, 2, 3, 4, 5)

_SECONDS_PER_HOUR = 3600.0


class ObservationError(ValueError):
    """An observation value is unusable (non-finite, out of range, missing).

    ``field`` is the name of the offending :class:`SectionObservation` field.
    """

    def __init__(self, field: str, message: str):
        super().__init__(f'SectionObservation.{field}: {message}')
        self.field = field


# -- Observation ------------------------------------------------------------------------

_ARTERIAL_FIELDS = ('dominant_phase', 'demand_e_veh_h', 'demand_s_veh_h', 'demand_w_veh_h',
                    'demand_n_veh_h')


def _check_real(field: str, value: Any, *, non_negative: bool, optional: bool = False):
    if value is None and optional:
        return
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ObservationError(field, f'must be a real number, got {value!r}')
    if not math.isfinite(float(value)):
        raise ObservationError(field, f'must be finite, got {value!r}')
    if non_negative and value < 0:
        raise ObservationError(field, f'must be >= 0, got {value!r}')


def _check_choice(field: str, value: Any, allowed: Sequence[int], *, optional: bool = False):
    if value is None and optional:
        return
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) \
            or int(value) not in allowed:
        raise ObservationError(field, f'must be an integer in {list(allowed)}, got {value!r}')


@dataclass(frozen=True)
class SectionObservation:
    """Measured and estimated traffic data of freeway section i and intersection k.

    Attributes:
        density_veh_km: Vehicle density rho_i of the whole section (all lanes), veh/km.
        net_flow_veh_h: Net flow q_i - q_{i+1} + r_i - s_i into the section, veh/h
            (may be negative).
        demand_e_veh_h, demand_s_veh_h, demand_w_veh_h, demand_n_veh_h: Estimated incoming
            demand of the east/south/west/north approach of intersection k, veh/h, or None
            when not available (uncoordinated agent only).
        onramp_queue_m: On-ramp queue length w_i^o, m (0 without an on-ramp).
        closed_lanes: Number of closed lanes n_c, 0 or 1.
        dominant_phase: Dominant signal phase n_p of intersection k in the next cycle,
            1..5, or None when not available (uncoordinated agent only).

    Raises:
        ObservationError: On construction, for a value that cannot be a valid state.
    """

    density_veh_km: float
    net_flow_veh_h: float
    demand_e_veh_h: float | None
    demand_s_veh_h: float | None
    demand_w_veh_h: float | None
    demand_n_veh_h: float | None
    onramp_queue_m: float
    closed_lanes: int
    dominant_phase: int | None

    def __post_init__(self):
        _check_real('density_veh_km', self.density_veh_km, non_negative=True)
        _check_real('net_flow_veh_h', self.net_flow_veh_h, non_negative=False)
        for name in ('demand_e_veh_h', 'demand_s_veh_h', 'demand_w_veh_h', 'demand_n_veh_h'):
            _check_real(name, getattr(self, name), non_negative=True, optional=True)
        _check_real('onramp_queue_m', self.onramp_queue_m, non_negative=True)
        _check_choice('closed_lanes', self.closed_lanes, CLOSED_LANES_VALUES)
        _check_choice('dominant_phase', self.dominant_phase, PHASE_VALUES, optional=True)


#: Greens within this many seconds of the longest count as tied (sums of simulation times).
_PHASE_TIE_S = 1e-6


def dominant_phase_ahead(green_ahead_s: Sequence[float]) -> int | None:
    """Dominant signal phase n_p of the next control cycle: the phase with the most green.

    Args:
        green_ahead_s: Seconds of green of phases 1..5 over the next control cycle (30 s),
            as the signal will run them; empty when not known.

    Returns:
        The phase number 1..5 (ties: the lowest number, as in a plan's dominant phase), or
        None when the greens are not known (empty, or no green at all).

    Raises:
        ObservationError: (field ``dominant_phase``) not 5 finite values >= 0.
    """
    if len(green_ahead_s) == 0:
        return None
    if len(green_ahead_s) != len(PHASE_VALUES):
        raise ObservationError('dominant_phase', f'green_ahead_s needs {len(PHASE_VALUES)} '
                               f'values, got {tuple(green_ahead_s)!r}')
    for g in green_ahead_s:
        _check_real('dominant_phase', g, non_negative=True)
    longest = max(green_ahead_s)
    if longest <= 0:
        return None
    return next(p for p, g in zip(PHASE_VALUES, green_ahead_s) if g >= longest - _PHASE_TIE_S)


# -- Discretisation ---------------------------------------------------------------------

def bin_grid(start: float, stop: float, step: float) -> tuple[float, ...]:
    """Bin values start, start + step, ..., stop (``stop - start`` a multiple of ``step``)."""
    count = int(round((stop - start) / step)) + 1
    return tuple(float(start + i * step) for i in range(count))


def nearest_bin(value: float, bins: Sequence[float]) -> int:
    """Index of the bin value nearest to ``value``, clamped to the ends.

    A value exactly midway between two bin values goes to the upper one.

    Args:
        value: Finite value, in the unit of ``bins``.
        bins: Strictly increasing bin values.
    """
    midpoints = [(lo + hi) / 2.0 for lo, hi in zip(bins[:-1], bins[1:])]
    return bisect_right(midpoints, value)


_SPEC_BIN_FIELDS = ('density_bins_veh_km', 'net_flow_bins_veh_h', 'demand_bins_veh_h',
                    'onramp_queue_bins_m')


@dataclass(frozen=True)
class DiscretisationSpec:
    """Bin values of the continuous state variables (defaults: the paper's).

    Attributes:
        density_bins_veh_km: Density bin values, veh/km (whole section).
        net_flow_bins_veh_h: Net-flow bin values, veh/h.
        demand_bins_veh_h: Bin values of each of the four approach demands, veh/h.
        onramp_queue_bins_m: On-ramp queue bin values, m.
        include_arterial: Whether the state holds n_p and the four demands (the coordinated
            agent) or not (the paper's "QL without coordination").
    """

    density_bins_veh_km: tuple[float, ...] = bin_grid(20.0, 150.0, 10.0)
    net_flow_bins_veh_h: tuple[float, ...] = bin_grid(0.0, 4000.0, 100.0)
    demand_bins_veh_h: tuple[float, ...] = bin_grid(0.0, 4000.0, 100.0)
    onramp_queue_bins_m: tuple[float, ...] = bin_grid(0.0, 500.0, 50.0)
    include_arterial: bool = True

    def __post_init__(self):
        for name in _SPEC_BIN_FIELDS:
            raw = getattr(self, name)
            try:
                values = tuple(float(v) for v in raw)
            except (TypeError, ValueError):
                raise ValueError(f'DiscretisationSpec.{name} must be a sequence of numbers, '
                                 f'got {raw!r}') from None
            if not values or not all(math.isfinite(v) for v in values):
                raise ValueError(f'DiscretisationSpec.{name} must be non-empty and finite')
            if any(b <= a for a, b in zip(values[:-1], values[1:])):
                raise ValueError(f'DiscretisationSpec.{name} must be strictly increasing')
            object.__setattr__(self, name, values)
        if not isinstance(self.include_arterial, bool):
            raise ValueError('DiscretisationSpec.include_arterial must be a bool')

    @property
    def state_fields(self) -> tuple[str, ...]:
        """Names of the state-tuple entries, in order (observation field names)."""
        base = ('density_veh_km', 'net_flow_veh_h', 'onramp_queue_m', 'closed_lanes')
        if not self.include_arterial:
            return base
        return base + _ARTERIAL_FIELDS

    def state_values(self) -> tuple[tuple[float, ...], ...]:
        """Bin values of each state-tuple entry, in order; entry j indexes list j."""
        base = (self.density_bins_veh_km, self.net_flow_bins_veh_h, self.onramp_queue_bins_m,
                tuple(float(v) for v in CLOSED_LANES_VALUES))
        if not self.include_arterial:
            return base
        return base + (tuple(float(v) for v in PHASE_VALUES),) + (self.demand_bins_veh_h,) * 4

    @property
    def state_length(self) -> int:
        """Number of entries of a state tuple (9, or 4 without the arterial variables)."""
        return len(self.state_fields)

    @property
    def n_states(self) -> int:
        """Size of the full discrete state space (most of it is never visited)."""
        return math.prod(len(v) for v in self.state_values())

    def discretise(self, obs: SectionObservation) -> tuple[int, ...]:
        """The state tuple of ``obs``: one bin index per entry of :attr:`state_fields`.

        Raises:
            ObservationError: An arterial field is None while the spec includes it.
        """
        state = []
        for name, values in zip(self.state_fields, self.state_values()):
            value = getattr(obs, name)
            if value is None:
                raise ObservationError(name, 'is None but the spec includes the arterial '
                                       'variables (include_arterial=True)')
            state.append(nearest_bin(float(value), values))
        return tuple(state)

    def check_state(self, state: Sequence[int]) -> tuple[int, ...]:
        """Validate a state tuple against this spec and return it as a tuple of ints.

        Raises:
            ValueError: Wrong length, a non-integer entry or an index out of range.
        """
        values = self.state_values()
        if len(state) != len(values):
            raise ValueError(f'state {tuple(state)!r} has {len(state)} entries, the spec '
                             f'expects {len(values)} ({", ".join(self.state_fields)})')
        key = []
        for name, index, bins in zip(self.state_fields, state, values):
            if isinstance(index, bool) or not isinstance(index, numbers.Integral) \
                    or not 0 <= index < len(bins):
                raise ValueError(f'state entry {name} = {index!r} is not a bin index in '
                                 f'[0, {len(bins) - 1}]')
            key.append(int(index))
        return tuple(key)

    def decode_state(self, state: Sequence[int]) -> dict:
        """Bin values of a state tuple, keyed by observation field name (for humans)."""
        key = self.check_state(state)
        return {name: bins[i] for name, i, bins in zip(self.state_fields, key,
                                                       self.state_values())}

    def to_dict(self) -> dict:
        """Plain, JSON-serialisable form (stored in the Q-table file)."""
        out = {name: list(getattr(self, name)) for name in _SPEC_BIN_FIELDS}
        out['include_arterial'] = self.include_arterial
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DiscretisationSpec:
        """Inverse of :meth:`to_dict`; refuses missing and unknown keys.

        Raises:
            ValueError: The dict does not describe a valid spec.
        """
        if not isinstance(data, Mapping):
            raise ValueError(f'a DiscretisationSpec dict is required, got {type(data).__name__}')
        expected = {f.name for f in fields(cls)}
        missing = expected - set(data)
        unknown = set(data) - expected
        if missing or unknown:
            raise ValueError(f'DiscretisationSpec dict: missing keys {sorted(missing)}, '
                             f'unknown keys {sorted(unknown)}')
        return cls(**{name: data[name] for name in expected})


# -- Actions ----------------------------------------------------------------------------

@dataclass(frozen=True)
class JointAction:
    """One entry of :data:`ACTIONS`.

    Attributes:
        index: Position in :data:`ACTIONS` (the Q-table column).
        vsl_change_kmh: Change of the section speed limit, km/h (-10, 0 or +10).
        red_s: Ramp-meter red time, s (0 = meter off); green is ``RM_GREEN_S``.
        lc_on: Lane-change advice upstream of the on-ramp merge.
    """

    index: int
    vsl_change_kmh: int
    red_s: float
    lc_on: bool

    @property
    def ramp_rate_veh_h(self) -> float:
        """On-ramp flow rate of the meter setting, veh/h (paper's table)."""
        return RM_RATES_VEH_H[RM_RED_S.index(self.red_s)]

    @property
    def meter_on(self) -> bool:
        """Whether the ramp meter is active (red time > 0)."""
        return self.red_s > 0.0


ACTIONS: tuple[JointAction, ...] = tuple(
    JointAction(index=16 * i_v + 2 * i_r + i_l, vsl_change_kmh=dv, red_s=red, lc_on=lc)
    for i_v, dv in enumerate(VSL_CHANGES_KMH)
    for i_r, red in enumerate(RM_RED_S)
    for i_l, lc in enumerate(LC_OPTIONS))

#: Number of joint actions (Q-table columns).
N_ACTIONS = len(ACTIONS)


def action_index(vsl_change_kmh: int, red_s: float, lc_on: bool) -> int:
    """Index in :data:`ACTIONS` of a component combination.

    Raises:
        ValueError: A component value is not in its set.
    """
    if vsl_change_kmh not in VSL_CHANGES_KMH:
        raise ValueError(f'vsl_change_kmh {vsl_change_kmh!r} not in {VSL_CHANGES_KMH}')
    if red_s not in RM_RED_S:
        raise ValueError(f'red_s {red_s!r} not in {RM_RED_S}')
    if lc_on not in LC_OPTIONS:
        raise ValueError(f'lc_on {lc_on!r} is not a bool')
    return (16 * VSL_CHANGES_KMH.index(vsl_change_kmh) + 2 * RM_RED_S.index(red_s)
            + LC_OPTIONS.index(bool(lc_on)))


def _check_speed_limit(speed_limit_kmh: float) -> float:
    if isinstance(speed_limit_kmh, bool) or not isinstance(speed_limit_kmh, numbers.Real) \
            or not math.isfinite(float(speed_limit_kmh)):
        raise ValueError(f'speed limit must be a finite number, got {speed_limit_kmh!r}')
    v = float(speed_limit_kmh)
    steps = (v - SPEED_LIMIT_MIN_KMH) / SPEED_LIMIT_STEP_KMH
    if not SPEED_LIMIT_MIN_KMH <= v <= SPEED_LIMIT_MAX_KMH or abs(steps - round(steps)) > 1e-9:
        raise ValueError(f'speed limit {speed_limit_kmh!r} km/h is not a multiple of '
                         f'{SPEED_LIMIT_STEP_KMH:g} in [{SPEED_LIMIT_MIN_KMH:g}, '
                         f'{SPEED_LIMIT_MAX_KMH:g}] km/h')
    return v


def available_actions(has_onramp: bool, speed_limit_kmh: float) -> tuple[int, ...]:
    """Indices of the joint actions usable now, ascending.

    Args:
        has_onramp: Whether the section has an on-ramp (RM and LC advice exist).
        speed_limit_kmh: Current speed limit v_i(t - T) of the section, km/h, on the grid
            {60, 70, ..., 100}.

    A VSL change that :func:`apply_vsl` would clamp to "hold" is left out (no duplicate
    actions), so there are 48/32 actions with an on-ramp and 3/2 without, inside the range
    and at a bound respectively.

    Raises:
        ValueError: ``speed_limit_kmh`` is not on the VSL grid.
    """
    v = _check_speed_limit(speed_limit_kmh)
    out = []
    for action in ACTIONS:
        if not has_onramp and (action.red_s != 0.0 or action.lc_on):
            continue
        if action.vsl_change_kmh != 0 and apply_vsl(v, action) == v:
            continue
        out.append(action.index)
    return tuple(out)


def apply_vsl(current_kmh: float, action: int | JointAction) -> float:
    """New speed limit after ``action``, km/h: ``min(100, max(60, v + change))``.

    The result never differs from ``current_kmh`` by more than 10 km/h and never leaves
    [60, 100] km/h.

    Args:
        current_kmh: Current speed limit, km/h, on the grid {60, 70, ..., 100}.
        action: A :class:`JointAction` or its index in :data:`ACTIONS`.

    Raises:
        ValueError: ``current_kmh`` is off the grid or the action index is out of range.
    """
    v = _check_speed_limit(current_kmh)
    if not isinstance(action, JointAction):
        if isinstance(action, bool) or not isinstance(action, numbers.Integral) \
                or not 0 <= action < N_ACTIONS:
            raise ValueError(f'action index {action!r} not in [0, {N_ACTIONS - 1}]')
        action = ACTIONS[int(action)]
    return min(SPEED_LIMIT_MAX_KMH, max(SPEED_LIMIT_MIN_KMH, v + action.vsl_change_kmh))


# -- Reward -----------------------------------------------------------------------------

def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) \
            or not math.isfinite(float(value)) or value <= 0:
        raise ValueError(f'{name} must be finite and > 0, got {value!r}')
    return float(value)


def _non_negative(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) \
            or not math.isfinite(float(value)) or value < 0:
        raise ValueError(f'{name} must be finite and >= 0, got {value!r}')
    return float(value)


def desired_density(demand_veh_h: float, bottleneck_capacity_veh_h: float,
                    free_flow_speed_kmh: float) -> float:
    """Desired density ``rho* = min{d, 0.95 C_b} / v_f``, veh/km (whole section).

    Args:
        demand_veh_h: Freeway vehicle input d, veh/h (the controller's estimate:
            ``ftc_ros.agent.controller.section_demand_veh_h``).
        bottleneck_capacity_veh_h: Bottleneck capacity C_b, veh/h (all lanes); use the
            section capacity C where there is no bottleneck.
        free_flow_speed_kmh: Free-flow speed v_f, km/h.

    Returns 0 for zero demand; :func:`reward` refuses a zero desired density, so callers
    must not compute rewards for an empty freeway.
    """
    d = _non_negative('demand_veh_h', demand_veh_h)
    c_b = _positive('bottleneck_capacity_veh_h', bottleneck_capacity_veh_h)
    v_f = _positive('free_flow_speed_kmh', free_flow_speed_kmh)
    return min(d, DESIRED_CAPACITY_FACTOR * c_b) / v_f


def reward(density_veh_km: float, onramp_queue_m: float, travel_time_s: float | None,
           section_length_km: float, free_flow_speed_kmh: float,
           desired_density_veh_km: float, reference_queue_m: float, *,
           clip_at_zero: bool = True) -> float:
    """Reward of one cycle, eq. ``eq:QLreward``, in [0, 1].

    With ``clip_at_zero`` False (a variant, not the paper's) the outer ``max{0, ...}`` is
    left out: R <= 1 and negative beyond ``rho = 2 rho*``, so it still ranks the actions
    in a queue, where the paper's R is 0 for every one.

    ``R = max{0, max{0, 1 - w_i / w_r} * min{1, L_i / (T_t v_f)} - (rho_i / rho* - 1)^2}``
    with ``L_i / (T_t v_f) = 3600 L_i[km] / (T_t[s] v_f[km/h])``, the free-flow travel
    time over the measured one.

    Choices where the paper is silent:

    * ``travel_time_s`` None (no vehicle crossed the section during the cycle): the
      travel-time term is 0, so R = 0.
    * ``L_i / (T_t v_f)`` is clamped to at most 1 (drivers with a speed factor above 1 beat
      the free-flow travel time); this keeps R <= 1 as the paper states.
    * ``1 - w_i / w_r`` is clamped at 0, so a queue beyond the reference gives
      ``R = max{0, -(...)^2} = 0``, the paper's "R = 0 when the on-ramp queue exceeds the
      reference value".

    Args:
        density_veh_km: Density rho_i of the section (all lanes), veh/km.
        onramp_queue_m: On-ramp queue w_i, m (0 without an on-ramp).
        travel_time_s: Mean travel time T_t of the vehicles that left the section during
            the cycle, s, or None if none did.
        section_length_km: Section length L_i, km.
        free_flow_speed_kmh: Free-flow speed v_f, km/h.
        desired_density_veh_km: rho* from :func:`desired_density`, veh/km, > 0.
        reference_queue_m: Reference on-ramp queue w_r, m, > 0.

    Raises:
        ValueError: A non-finite or out-of-range argument.
    """
    rho = _non_negative('density_veh_km', density_veh_km)
    queue = _non_negative('onramp_queue_m', onramp_queue_m)
    length = _positive('section_length_km', section_length_km)
    v_f = _positive('free_flow_speed_kmh', free_flow_speed_kmh)
    rho_star = _positive('desired_density_veh_km', desired_density_veh_km)
    w_r = _positive('reference_queue_m', reference_queue_m)
    if travel_time_s is None:
        speed_term = 0.0
    else:
        t_t = _positive('travel_time_s', travel_time_s)
        speed_term = min(1.0, _SECONDS_PER_HOUR * length / (t_t * v_f))
    queue_term = max(0.0, 1.0 - queue / w_r)
    value = queue_term * speed_term - (rho / rho_star - 1.0) ** 2
    return max(0.0, value) if clip_at_zero else value
