"""Traffic-responsive signal planning for the whole corridor (pure core, no ROS, no SUMO).

:class:`CorridorSignalPlanner` turns, every planning period, the approach counts into the
paper's entrance demands (:func:`entrance_demands_from_counts`, :class:`EntranceDemands`),
estimates every approach demand by the paper's recursion and plans each intersection with
the cycle model; before the first period ends it plans with the historical demands.  The
dominant phase and the estimated demands of each intersection are what the freeway agent
reads.  Units: counts and demands veh/h, times s.  See docs/CORRIDOR.md (the signals) and
docs/SIGNALS.md.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from ftc_contracts.signals import IntersectionSignalState

from .planner import (APPROACHES, DEFAULT_CONFIG, PlannerConfig, estimate_demands,
                      plan_intersection)


@dataclass(frozen=True)
class EntranceDemands:
    """The corridor's external inputs (veh/h), intersections 1..K in order."""

    east_veh_h: tuple[float, ...]     # d^E_k, eastbound input of each intersection
    west_veh_h: tuple[float, ...]     # d^W_k, westbound input (off-ramp traffic excluded)
    north_end_veh_h: float            # d^S_1
    south_end_veh_h: float            # d^N_K


def entrance_demands_from_counts(counts_veh_h: Sequence[Mapping[str, float]],
                                 offramp_flow_veh_h: Sequence[float],
                                 offramp_west_share: Sequence[float]) -> EntranceDemands:
    """Entrance demands from one period's approach counts (veh/h, by approach per k).

    ``offramp_flow_veh_h[k-1]`` is the off-ramp flow beside intersection k (0 without one)
    and ``offramp_west_share[k-1]`` the share of it that turns west into the intersection.
    """
    K = len(counts_veh_h)
    if len(offramp_flow_veh_h) != K or len(offramp_west_share) != K:
        raise ValueError(f'need {K} off-ramp flows and shares, got '
                         f'{len(offramp_flow_veh_h)} and {len(offramp_west_share)}')
    west = tuple(max(0.0, c['W'] - q * y) for c, q, y in
                 zip(counts_veh_h, offramp_flow_veh_h, offramp_west_share))
    return EntranceDemands(east_veh_h=tuple(float(c['E']) for c in counts_veh_h),
                           west_veh_h=west, north_end_veh_h=float(counts_veh_h[0]['S']),
                           south_end_veh_h=float(counts_veh_h[-1]['N']))


class CorridorSignalPlanner:
    """Plans every intersection each planning period from averaged counts.

    Args:
        turning_ratios: per intersection (1..K in order), approach -> movement -> ratio.
        offramp_mean_veh_h: historical mean off-ramp flow s-bar beside each intersection
            (0 where there is none), veh/h.
        offramp_west_share: share of each off-ramp's traffic turning west (0 where none).
        historical: entrance demands used until the first period has been counted.
        config: planner parameters (cycle model, saturation flow, cycle options).
    """

    def __init__(self, turning_ratios: Sequence[Mapping[str, Mapping[str, float]]],
                 offramp_mean_veh_h: Sequence[float], offramp_west_share: Sequence[float],
                 historical: EntranceDemands, config: PlannerConfig = DEFAULT_CONFIG):
        self.turning_ratios = tuple(turning_ratios)
        self.offramp_mean_veh_h = tuple(offramp_mean_veh_h)
        self.offramp_west_share = tuple(offramp_west_share)
        self.config = config
        self.n = len(self.turning_ratios)
        self._sum = [{d: 0.0 for d in APPROACHES} for _ in range(self.n)]
        self._offramp_sum = [0.0] * self.n
        self._cycles = 0
        self.state = self.plan(historical)

    def plan(self, entrances: EntranceDemands) -> tuple[IntersectionSignalState, ...]:
        """Estimate the approach demands and plan every intersection."""
        estimated = estimate_demands(
            demand_e_veh_h=entrances.east_veh_h, demand_w_veh_h=entrances.west_veh_h,
            demand_s_north_end_veh_h=entrances.north_end_veh_h,
            demand_n_south_end_veh_h=entrances.south_end_veh_h,
            turning_ratios=self.turning_ratios, offramp_mean_veh_h=self.offramp_mean_veh_h,
            tolerance=self.config.ratio_tolerance)
        return tuple(IntersectionSignalState(k + 1, plan_intersection(
            d, r, self.config, intersection=k + 1), d)
            for k, (d, r) in enumerate(zip(estimated, self.turning_ratios)))

    def observe(self, counts_veh_h: Sequence[Mapping[str, float]],
                offramp_flow_veh_h: Sequence[float]) -> None:
        """Add one control cycle's approach counts and off-ramp flows (veh/h)."""
        for acc, c in zip(self._sum, counts_veh_h):
            for d in APPROACHES:
                acc[d] += c[d]
        for k, q in enumerate(offramp_flow_veh_h):
            self._offramp_sum[k] += q
        self._cycles += 1

    def replan(self) -> tuple[IntersectionSignalState, ...]:
        """Plan from the counts averaged since the last replan (keeps the plans if none)."""
        if self._cycles == 0:
            return self.state
        n = self._cycles
        counts = [{d: acc[d] / n for d in APPROACHES} for acc in self._sum]
        offramp = [q / n for q in self._offramp_sum]
        self.state = self.plan(entrance_demands_from_counts(counts, offramp,
                                                            self.offramp_west_share))
        self._sum = [{d: 0.0 for d in APPROACHES} for _ in range(self.n)]
        self._offramp_sum = [0.0] * self.n
        self._cycles = 0
        return self.state
