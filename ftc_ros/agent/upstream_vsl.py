"""Most-upstream VSL sign: its speed limit v0 and the lower bound of its distance L0.

Yuan and Ioannou, subsection "Other Variables and Parameters", eqs. ``eq:v0_VSLcommand``
and ``eq:l0_bound``.  Offers the pure equations (:func:`upstream_speed_limit_kmh`,
:func:`l0_lower_bound_km`, :func:`bottleneck_case`, :func:`stretch_to_lane_drop`,
:func:`snap_to_vsl_grid`, :func:`incident_persists`) and :class:`UpstreamVsl`, which the
coordinated controller runs when ``upstream_vsl.enabled`` (the default).

Units: w and v0 in km/h, rho_j in veh/km and C_b in veh/h over all lanes, L0 in km (m
where named ``_m``).  See docs/AGENT.md ("Upstream VSL sign").
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import enum
import math
import numbers

from ftc_ros.agent.mdp import SPEED_LIMIT_MAX_KMH, SPEED_LIMIT_MIN_KMH, SPEED_LIMIT_STEP_KMH


class BottleneckCase(enum.Enum):
    """Which throughput the upstream speed limit is sized for."""

    NONE = 'none'
    NO_CAPACITY_DROP = 'no_capacity_drop'
    CAPACITY_DROP = 'capacity_drop'


def _finite(name: str, value: float | None, *, positive: bool = False,
            non_negative: bool = False) -> float:
    if value is None or isinstance(value, bool) or not isinstance(value, numbers.Real) \
            or not math.isfinite(float(value)):
        raise ValueError(f'{name} must be a finite number, got {value!r}')
    if positive and value <= 0:
        raise ValueError(f'{name} must be > 0, got {value!r}')
    if non_negative and value < 0:
        raise ValueError(f'{name} must be >= 0, got {value!r}')
    return float(value)


def _capacity_drop(value: float | None) -> float:
    eps0 = _finite('capacity_drop_factor', value)
    if not 0.0 < eps0 < 1.0:
        raise ValueError(f'capacity_drop_factor must be in (0, 1), got {value!r}')
    return eps0


def bottleneck_throughput_veh_h(case: BottleneckCase, bottleneck_capacity_veh_h: float,
                                capacity_drop_factor: float | None = None) -> float:
    """Throughput the upstream limit is sized for, veh/h: C_b or (1 - eps0) C_b.

    Raises:
        ValueError: ``case`` is NONE (no bottleneck throughput), or bad arguments.
    """
    c_b = _finite('bottleneck_capacity_veh_h', bottleneck_capacity_veh_h, positive=True)
    if case is BottleneckCase.NO_CAPACITY_DROP:
        return c_b
    if case is BottleneckCase.CAPACITY_DROP:
        return (1.0 - _capacity_drop(capacity_drop_factor)) * c_b
    raise ValueError(f'no bottleneck throughput for case {case!r}')


def upstream_speed_limit_kmh(case: BottleneckCase, *, free_flow_speed_kmh: float,
                             backward_wave_speed_kmh: float | None = None,
                             jam_density_veh_km: float | None = None,
                             bottleneck_capacity_veh_h: float | None = None,
                             capacity_drop_factor: float | None = None) -> float:
    """Upstream speed limit v0, km/h, eq. ``eq:v0_VSLcommand``.

    * ``NONE``: v_f.
    * ``NO_CAPACITY_DROP``: ``w C_b / (w rho_j - C_b)``.
    * ``CAPACITY_DROP``: ``w (1 - eps0) C_b / (w rho_j - (1 - eps0) C_b)``.

    Args:
        case: The bottleneck situation.
        free_flow_speed_kmh: v_f, km/h.
        backward_wave_speed_kmh: w, km/h (> 0); needed unless ``case`` is NONE.
        jam_density_veh_km: rho_j, veh/km over all lanes; needed unless NONE.
        bottleneck_capacity_veh_h: C_b, veh/h over all lanes; needed unless NONE.
        capacity_drop_factor: eps0 in (0, 1); needed for CAPACITY_DROP.

    Raises:
        ValueError: A missing or invalid argument, or ``w rho_j <= Q`` (the throughput Q
            is not below the wave capacity w rho_j, so no finite v0 limits the flow to Q).
    """
    if not isinstance(case, BottleneckCase):
        raise ValueError(f'case must be a BottleneckCase, got {case!r}')
    v_f = _finite('free_flow_speed_kmh', free_flow_speed_kmh, positive=True)
    if case is BottleneckCase.NONE:
        return v_f
    w = _finite('backward_wave_speed_kmh', backward_wave_speed_kmh, positive=True)
    rho_j = _finite('jam_density_veh_km', jam_density_veh_km, positive=True)
    throughput = bottleneck_throughput_veh_h(case, bottleneck_capacity_veh_h,
                                             capacity_drop_factor)
    wave_capacity = w * rho_j
    if wave_capacity <= throughput:
        raise ValueError(f'w rho_j = {wave_capacity:g} veh/h must exceed the throughput '
                         f'{throughput:g} veh/h; no speed limit yields that flow')
    return w * throughput / (wave_capacity - throughput)


def snap_to_vsl_grid(speed_kmh: float, *, rounding: str = 'down',
                     min_kmh: float = SPEED_LIMIT_MIN_KMH) -> float:
    """Round a speed to a displayable limit: a multiple of 10 km/h in [min_kmh, 100] km/h.

    Args:
        speed_kmh: Speed, km/h (e.g. from :func:`upstream_speed_limit_kmh`).
        rounding: ``'down'`` (default; conservative, since the flow a limit lets through
            grows with it, rounding down keeps q_1 at or below the throughput) or
            ``'nearest'`` (halves go up).
        min_kmh: The lowest limit, km/h (the paper's 60 by default).

    Raises:
        ValueError: Non-finite speed or unknown ``rounding``.
    """
    v = _finite('speed_kmh', speed_kmh)
    steps = v / SPEED_LIMIT_STEP_KMH
    if rounding == 'down':
        snapped = math.floor(steps + 1e-9) * SPEED_LIMIT_STEP_KMH
    elif rounding == 'nearest':
        snapped = math.floor(steps + 0.5) * SPEED_LIMIT_STEP_KMH
    else:
        raise ValueError(f"rounding must be 'down' or 'nearest', got {rounding!r}")
    return float(min(SPEED_LIMIT_MAX_KMH, max(min_kmh, snapped)))


def l0_lower_bound_km(*, free_flow_speed_kmh: float, mean_density_veh_km: float,
                      bottleneck_capacity_veh_h: float, capacity_drop_factor: float,
                      upstream_speed_limit_kmh: float, upstream_density_veh_km: float,
                      bottleneck_distance_km: float) -> float:
    """Lower bound of the distance L0 of the upstream VSL sign, km, eq. ``eq:l0_bound``.

    ``L0 > (v_f rho_bar(t0) - (1 - eps0) C_b) v0 L_b / (((1 - eps0) C_b - v0 rho_0(t0)) v_f)``

    The printed equation has an unbalanced parenthesis in its numerator,
    ``v_f rho_bar(t0) - (1 - eps0) C_b) v0 L_b``; it is read as the quotient above, i.e.
    the excess of the segment flow v_f rho_bar over the dropped capacity, times v0 L_b,
    over the spare dropped capacity left by the upstream flow v0 rho_0, times v_f.  The
    paper places the sign "slightly" beyond this bound.  A bound <= 0 (the segment flow is
    already below the dropped capacity) is returned as is: then any L0 >= 0 satisfies it.

    Args:
        free_flow_speed_kmh: v_f, km/h.
        mean_density_veh_km: rho_bar(t0), mean density of the segment at the incident time
            t0, veh/km (all lanes).
        bottleneck_capacity_veh_h: C_b, veh/h (all lanes).
        capacity_drop_factor: eps0 in (0, 1).
        upstream_speed_limit_kmh: v0, km/h.
        upstream_density_veh_km: rho_0(t0), density in the upstream VSL zone at t0, veh/km.
        bottleneck_distance_km: L_b, distance from the start of section 1 to the lane-drop
            bottleneck, km.

    Raises:
        ValueError: Invalid arguments, or ``(1 - eps0) C_b - v0 rho_0 <= 0`` (the upstream
            flow already reaches the dropped capacity, so no finite L0 exists).
    """
    v_f = _finite('free_flow_speed_kmh', free_flow_speed_kmh, positive=True)
    rho_bar = _finite('mean_density_veh_km', mean_density_veh_km, non_negative=True)
    c_b = _finite('bottleneck_capacity_veh_h', bottleneck_capacity_veh_h, positive=True)
    eps0 = _capacity_drop(capacity_drop_factor)
    v0 = _finite('upstream_speed_limit_kmh', upstream_speed_limit_kmh, positive=True)
    rho_0 = _finite('upstream_density_veh_km', upstream_density_veh_km, non_negative=True)
    l_b = _finite('bottleneck_distance_km', bottleneck_distance_km, non_negative=True)
    dropped = (1.0 - eps0) * c_b
    denominator = (dropped - v0 * rho_0) * v_f
    if denominator <= 0:
        raise ValueError(f'(1 - eps0) C_b - v0 rho_0 = {dropped - v0 * rho_0:g} veh/h is '
                         '<= 0: the upstream flow reaches the dropped capacity, no L0 bound '
                         'exists')
    return (v_f * rho_bar - dropped) * v0 * l_b / denominator


#: When a closed lane counts as a bottleneck (``upstream_vsl.activation``): 'queue', once
#: its section or one upstream of it reaches the critical density (the demand exceeds what
#: the incident passes, and a queue forms); 'spillback', once a section upstream of its
#: own does (the queue has grown out of the incident's section; its own section when it
#: is the first, with no detected section upstream); 'closed_lane', from the closure on.
ACTIVATIONS = ('queue', 'spillback', 'closed_lane')


def _active(densities_veh_km: Sequence[float], lanes: Sequence[int],
            critical_density_veh_km_lane: float) -> list[bool]:
    """Per section: at or above its critical density (per lane x lanes)."""
    return [d >= critical_density_veh_km_lane * n for d, n in zip(densities_veh_km, lanes)]


def bottleneck_case(densities_veh_km: Sequence[float], lanes: Sequence[int],
                    closed_lanes: Sequence[int],
                    critical_density_veh_km_lane: float, *,
                    activation: str = 'queue',
                    merge_density_veh_km_lane: float | None = None,
                    merge_reach_sections: int | None = None) -> BottleneckCase:
    """The corridor's bottleneck situation from one cycle of section readings.

    A section whose density reaches its critical density (per lane x lanes) is an active
    bottleneck: there the demand exceeds the capacity and a queue forms.  A closed lane
    (the incident) is a bottleneck with capacity drop, with ``activation`` 'queue' once
    its section or a section upstream of it is active (before that its demand is below
    what it passes, and there is no inflow to hold back), with 'spillback' once a section
    upstream of its own is active (its own if it is the first section; until then the
    incident's own section is not a bottleneck either), with 'closed_lane' from the
    closure on.  Otherwise a section at or above ``merge_density_veh_km_lane`` (per lane x
    lanes; None: the critical density) is a bottleneck without capacity drop, among the
    first ``merge_reach_sections`` sections only (None: any); otherwise there is none.
    """
    if activation not in ACTIVATIONS:
        raise ValueError(f'activation must be one of {ACTIVATIONS}, got {activation!r}')
    active = _active(densities_veh_km, lanes, critical_density_veh_km_lane)
    closed = [k for k, c in enumerate(closed_lanes) if c > 0]
    if closed:
        k = closed[0]
        if activation == 'closed_lane' or any(active[:k + 1]) and (
                activation == 'queue' or k == 0 or any(active[:k])):
            return BottleneckCase.CAPACITY_DROP
    if merge_density_veh_km_lane is not None:
        active = _active(densities_veh_km, lanes, merge_density_veh_km_lane)
    if closed and activation == 'spillback':
        active[closed[0]] = False  # the incident's queue, still inside its own section
    if merge_reach_sections is not None:
        active = active[:merge_reach_sections]   # merges beyond the sign's reach
    if any(active):
        return BottleneckCase.NO_CAPACITY_DROP
    return BottleneckCase.NONE


def incident_persists(was_on: bool, densities_veh_km: Sequence[float],
                      lanes: Sequence[int], closed_lanes: Sequence[int],
                      critical_density_veh_km_lane: float) -> bool:
    """Whether an incident episode goes on this cycle: from the first cycle with a closed
    lane, until the first cycle with no closed lane and no section at or above its
    critical density (per lane x lanes), i.e. until the incident's queue has cleared.

    Args:
        was_on: Whether the episode was on at the last cycle.
        densities_veh_km: The sections' densities, veh/km (all lanes).
        lanes: Their mainline lanes, same order.
        closed_lanes: Their closed lanes, same order.
        critical_density_veh_km_lane: Density per lane at capacity, veh/km/lane.
    """
    if any(c > 0 for c in closed_lanes):
        return True
    return was_on and any(_active(densities_veh_km, lanes, critical_density_veh_km_lane))


def stretch_to_lane_drop(lengths_m: Sequence[float], densities_veh_km: Sequence[float],
                         lane_drop_offset_m: float) -> tuple[float, float]:
    """L_b and rho_bar of eq. ``eq:l0_bound``: the freeway from the start of section 1 to
    the lane drop.

    Args:
        lengths_m: Section lengths, m, from section 1 to the section of the lane drop
            (the first that reports a closed lane), in order.
        densities_veh_km: Their densities, veh/km (all lanes), same order.
        lane_drop_offset_m: Where the lane drop lies in the last section, m from its start
            (at most its length).

    Returns:
        (L_b km, rho_bar veh/km): the distance to the lane drop, and the length-weighted
        mean density over it (the last section's density for its part before the drop;
        that density alone when L_b is 0).
    """
    parts = list(lengths_m[:-1]) + [min(lane_drop_offset_m, lengths_m[-1])]
    l_b_m = sum(parts)
    if l_b_m <= 0:
        return 0.0, float(densities_veh_km[-1])
    return l_b_m / 1000.0, sum(l * d for l, d in zip(parts, densities_veh_km)) / l_b_m


@dataclass(frozen=True)
class UpstreamVslConfig:
    """Parameters of the upstream sign (``config/agent.yaml: upstream_vsl``).

    Attributes:
        enabled: Command v0 (else the upstream zone keeps the freeway speed).
        backward_wave_speed_kmh: w of the triangular fundamental diagram, km/h.
        jam_density_veh_km_lane: rho_j per lane, veh/km/lane.
        critical_density_veh_km_lane: density per lane at capacity, veh/km/lane.
        l0_margin: L0 = margin x its lower bound ("slightly greater"), > 1.
        l0_min_m: L0 when the bound is below it (or <= 0), m.
        speed_min_kmh: The sign's lowest limit, km/h, a multiple of 10 (the paper's 60).
        lane_drop_offset_m: Where the lane drop (the start of the blocked stretch) lies in
            the section that reports the closed lane, m from the section's start.
        activation: When a closed lane is a bottleneck (:data:`ACTIVATIONS`): 'queue'
            once it queues, 'spillback' once its queue leaves its section, 'closed_lane'
            from the closure on.
        during_incident: Size the sign for the incident as well (True, the paper's).
            False: over an incident episode (:func:`incident_persists`) the sign shows
            v_f and leaves the incident to the sections' commands; merge bottlenecks
            outside it are still the sign's.
        merge_density_veh_km_lane: The density per lane at which a section with no
            closed lane counts as a merge bottleneck (C_b = the merge capacity), veh/km/lane;
            None (the paper's): the critical density.  Below it, the sign acts before the
            merge breaks down.
        confirm_cycles: Cycles in a row a bottleneck must be read before the sign acts
            on it (1, the paper's: on the first).  2 is a detector debounce: a section
            that touches its critical density for one cycle does not slow the zone.
        merge_reach_sections: The sections, counted from the first (the one the sign's
            zone feeds), whose merges the sign acts on; None (the paper's): every
            section.  The incident counts wherever it is.
    """

    enabled: bool = True
    backward_wave_speed_kmh: float = 19.4
    jam_density_veh_km_lane: float = 133.3
    critical_density_veh_km_lane: float = 28.1
    l0_margin: float = 1.1
    l0_min_m: float = 500.0
    speed_min_kmh: float = SPEED_LIMIT_MIN_KMH
    lane_drop_offset_m: float = 550.0
    activation: str = 'queue'
    during_incident: bool = True
    merge_density_veh_km_lane: float | None = None
    confirm_cycles: int = 1
    merge_reach_sections: int | None = None


class UpstreamVsl:
    """v0 every cycle (eq. ``eq:v0_VSLcommand``) and L0 once, when the incident becomes a
    bottleneck (t0).

    v0 is sized for the bottleneck case of the cycle (:func:`bottleneck_case`), snapped down
    to the VSL grid {speed_min_kmh, ..., 100} km/h, and changed by at most 10 km/h per
    cycle like every limit.  L0 (eq. ``eq:l0_bound``) is computed at the first cycle whose
    case is the incident's (a closed lane that queues, or whose queue spills back, or any
    closed lane, by ``activation``), with L_b the distance from the start of section 1 to the lane
    drop (``lane_drop_offset_m`` into the first section with a closed lane), rho_bar(t0)
    the mean density over it (:func:`stretch_to_lane_drop`), and rho_0(t0) estimated as the
    inflow of section 1 over v_f (the upstream zone is not detected); it is then kept (it
    places the sign).  Before the incident (or without one), v0 covers the whole upstream
    zone (``length_m`` None).  With ``during_incident`` False the sign asks for v_f over an
    incident episode (the controller's, :func:`incident_persists`) and places no L0.
    A bottleneck counts once it has been read ``confirm_cycles`` cycles in a row (any
    case but NONE); until then the cycle's case is NONE.
    """

    def __init__(self, config: UpstreamVslConfig, *, free_flow_speed_kmh: float,
                 capacity_no_incident_veh_h: float, capacity_incident_veh_h: float,
                 capacity_drop_factor: float):
        self.config = config
        self.v_f = float(free_flow_speed_kmh)
        self.c_merge = float(capacity_no_incident_veh_h)
        self.c_incident = float(capacity_incident_veh_h)
        self.eps0 = float(capacity_drop_factor)
        self.reset()

    def reset(self) -> None:
        self.speed_kmh = self.v_f
        self.length_m: float | None = None
        self.case = BottleneckCase.NONE
        self._placed = False
        self._streak = 0                  # cycles in a row with a bottleneck read

    def step(self, sections, lanes: Sequence[int], *,
             incident_episode: bool = False) -> tuple[float, float | None]:
        """(v0 km/h, L0 m or None for the whole zone) for the next cycle.

        Args:
            sections: The cycle's readings (objects with ``density_veh_km``,
                ``closed_lanes``, ``inflow_veh_h``, ``length_m``), in section order.
            lanes: The mainline lanes of each section, same order.
            incident_episode: Whether an incident episode is on (:func:`incident_persists`);
                it matters only with ``during_incident`` False.
        """
        c = self.config
        lanes = list(lanes)
        case = bottleneck_case([r.density_veh_km for r in sections], lanes,
                               [r.closed_lanes for r in sections],
                               c.critical_density_veh_km_lane, activation=c.activation,
                               merge_density_veh_km_lane=c.merge_density_veh_km_lane,
                               merge_reach_sections=c.merge_reach_sections)
        if incident_episode and not c.during_incident:
            case = BottleneckCase.NONE    # the incident is the sections' to handle
        self._streak = self._streak + 1 if case is not BottleneckCase.NONE else 0
        if self._streak < c.confirm_cycles:
            case = BottleneckCase.NONE    # not read long enough yet
        c_b = self.c_incident if case is BottleneckCase.CAPACITY_DROP else self.c_merge
        rho_j = c.jam_density_veh_km_lane * max(lanes)
        try:
            raw = upstream_speed_limit_kmh(
                case, free_flow_speed_kmh=self.v_f,
                backward_wave_speed_kmh=c.backward_wave_speed_kmh, jam_density_veh_km=rho_j,
                bottleneck_capacity_veh_h=c_b, capacity_drop_factor=self.eps0)
        except ValueError:
            raw = c.speed_min_kmh         # no finite v0 holds the flow: the lowest limit
        wanted = snap_to_vsl_grid(raw, rounding='down', min_kmh=c.speed_min_kmh)
        self.speed_kmh = min(self.speed_kmh + SPEED_LIMIT_STEP_KMH,
                             max(self.speed_kmh - SPEED_LIMIT_STEP_KMH, wanted))
        if case is BottleneckCase.CAPACITY_DROP and not self._placed:
            self.length_m = self._l0_m(sections, c_b, wanted)
            self._placed = True
        self.case = case
        return self.speed_kmh, self.length_m

    def _l0_m(self, sections, c_b: float, v0_kmh: float) -> float | None:
        """L0, m, at the incident time for the sign's v0 (km/h); None: the whole zone."""
        k = next(j for j, r in enumerate(sections) if r.closed_lanes > 0)
        upto = sections[:k + 1]
        c = self.config
        l_b_km, rho_bar = stretch_to_lane_drop([r.length_m for r in upto],
                                               [r.density_veh_km for r in upto],
                                               c.lane_drop_offset_m)
        try:
            bound_km = l0_lower_bound_km(
                free_flow_speed_kmh=self.v_f, mean_density_veh_km=rho_bar,
                bottleneck_capacity_veh_h=c_b, capacity_drop_factor=self.eps0,
                upstream_speed_limit_kmh=v0_kmh,
                upstream_density_veh_km=sections[0].inflow_veh_h / self.v_f,
                bottleneck_distance_km=l_b_km)
        except ValueError:
            return None                   # no finite bound: the whole zone
        return max(c.l0_min_m, c.l0_margin * bound_km * 1000.0)
