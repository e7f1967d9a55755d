"""What the simulator (or a field detector system) reports each control cycle.

Units: time s, speed km/h, length m, flow veh/h, density veh/km. See docs/INTERFACES.md.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SectionReading:
    """What the detectors of freeway section ``index`` saw over the last control cycle."""

    index: int
    time_s: float
    density_veh_km: float          # mean over the cycle, every lane of the section's
    #                                freeway edges (the auxiliary lanes of the deceleration
    #                                and acceleration stretches included)
    inflow_veh_h: float            # mainline flow at the section start (q_i)
    outflow_veh_h: float           # mainline flow at the section end (q_{i+1})
    onramp_flow_veh_h: float       # r_i (0 without on-ramp)
    offramp_flow_veh_h: float      # s_i (0 without off-ramp)
    onramp_queue_m: float          # mean queue on the ramp over the cycle
    closed_lanes: int
    travel_times_s: tuple[float, ...]  # of the vehicles that crossed the section this cycle
    speed_limit_kmh: float
    length_m: float
    #: mean queue on the off-ramp over the cycle, m (0 without off-ramp); a queue near the
    #: ramp's length spills back onto the freeway
    offramp_queue_m: float = 0.0
    #: occupancy over the cycle of the detectors just downstream of the on-ramp merge
    #: (where the acceleration lane has ended; all mainline lanes), % (0 without on-ramp):
    #: ALINEA's o_out
    merge_occupancy_pct: float = 0.0
    #: vehicles that joined the on-ramp over the cycle (counted where the cross street's
    #: ramp link starts, upstream of the storage), veh/h: the ramp's demand, whatever the
    #: meter lets through (0 without on-ramp)
    onramp_arrivals_veh_h: float = 0.0

    @property
    def net_flow_veh_h(self) -> float:
        """q_i - q_{i+1} + r_i - s_i."""
        return (self.inflow_veh_h - self.outflow_veh_h + self.onramp_flow_veh_h
                - self.offramp_flow_veh_h)


@dataclass(frozen=True)
class IntersectionReading:
    """Approach counts (veh/h over the cycle) and mean queue lengths (m) of intersection k."""

    index: int
    time_s: float
    counts_veh_h: dict[str, float]
    queue_m: dict[str, float]
    #: seconds of green of phases 1..5 over the next control cycle, as the signal will run
    #: them from time_s (empty when not known)
    green_ahead_s: tuple[float, ...] = ()
