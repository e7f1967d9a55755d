"""Wire the corridor signal planner to a run: build it from the demand table, feed it the
seam's readings each control cycle, and apply its plans every planning period."""
from __future__ import annotations

from arterial_ros.corridor_planner import CorridorSignalPlanner, EntranceDemands
from arterial_ros.planner import MOVEMENTS, PlannerConfig
from ftc_contracts.readings import IntersectionReading, SectionReading
from ftc_contracts.signals import IntersectionSignalState

from .demand import DemandTable, mean_turning_ratios
from .network import NetworkSpec
from .sumo_seam import Simulation


def _mean(options: dict, key: str) -> float:
    return options[key][0] if key in options else 0.0


def build_planner(spec: NetworkSpec, table: DemandTable, demand_factor: float,
                  config: PlannerConfig, *, offramp_west_only: bool = False
                  ) -> CorridorSignalPlanner:
    """A planner with the table's mean turning ratios and historical (mean) demands.

    ``offramp_west_only``: the westbound estimate adds the share of the historical off-ramp
    mean that turns west into the intersection, not the whole mean (the paper's
    d~W = d^W + s-bar; ``simulation.offramp_estimate: west_share``, docs/SIGNALS.md)."""
    K = spec.n_intersections
    n_sec = len(spec.sections)
    ratios = mean_turning_ratios(table)
    rows = table.intersections
    east = tuple(sum(rows[k]['E'][m][0] for m in MOVEMENTS) * demand_factor
                 for k in range(1, K + 1))
    west, sbar, share = [], [], []
    for k in range(1, K + 1):
        term = table.terminals.get(k, {})
        if k <= n_sec:
            west.append(_mean(term.get('westbound', {}), 'west') * demand_factor)
            off = term.get('offramp', {})
            total = _mean(off, 'west') + _mean(off, 'east')
            share.append(_mean(off, 'west') / total if total > 0 else 0.0)
            has_off = spec.sections[k - 1].offramp
            mean = table.offramp_mean_veh_h[k - 1] * demand_factor if has_off else 0.0
            sbar.append(mean * share[-1] if offramp_west_only else mean)
        else:
            west.append(sum(rows[k]['W'][m][0] for m in MOVEMENTS) * demand_factor)
            share.append(0.0)
            sbar.append(0.0)
    historical = EntranceDemands(
        east_veh_h=east, west_veh_h=tuple(west),
        north_end_veh_h=sum(rows[1]['S'][m][0] for m in MOVEMENTS) * demand_factor,
        south_end_veh_h=sum(rows[K]['N'][m][0] for m in MOVEMENTS) * demand_factor)
    return CorridorSignalPlanner([ratios[k] for k in range(1, K + 1)], sbar, share,
                                 historical, config)


class SignalControl:
    """Runs the planner's plans at every intersection, replanning every ``period_s``."""

    def __init__(self, planner: CorridorSignalPlanner, period_s: float):
        self.planner = planner
        self.period_s = float(period_s)
        self._next_s = 0.0
        self.log: list[tuple[float, tuple[IntersectionSignalState, ...]]] = []

    @property
    def state(self) -> tuple[IntersectionSignalState, ...]:
        return self.planner.state

    def apply(self, sim: Simulation) -> None:
        for st in self.planner.state:
            sim.set_signal_plan(st.index, st.plan.cycle_s, list(st.plan.greens_s))
        self.log.append((sim.time_s, self.planner.state))

    def begin(self, time_s: float = 0.0) -> None:
        """Start counting at ``time_s`` (s): the first replan comes one period later."""
        self._next_s = float(time_s) + self.period_s

    def start(self, sim: Simulation) -> None:
        """Apply the historical plans to ``sim`` and start counting."""
        self.apply(sim)
        self.begin(sim.time_s)

    def observe(self, time_s: float, sections: list[SectionReading],
                intersections: list[IntersectionReading]) -> bool:
        """Count one control cycle that ended at ``time_s`` (s); True when it replanned.

        Pure: the new plans are in :attr:`state`, for the caller to apply (the ROS planner
        node publishes them; :meth:`step` applies them to an in-process simulation)."""
        offramp = [0.0] * len(intersections)
        for r in sections:
            if r.index <= len(offramp):
                offramp[r.index - 1] = r.offramp_flow_veh_h
        self.planner.observe([r.counts_veh_h for r in intersections], offramp)
        if time_s + 1e-9 >= self._next_s:
            self.planner.replan()
            self._next_s += self.period_s
            return True
        return False

    def step(self, sim: Simulation, sections: list[SectionReading],
             intersections: list[IntersectionReading]) -> None:
        """After each control cycle: count, and replan + apply when a period is over."""
        if self.observe(sim.time_s, sections, intersections):
            self.apply(sim)
