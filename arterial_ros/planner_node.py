"""ROS 2 signal planner node: the corridor's traffic-responsive plans, over topics.

    signal_planner --ros-args --params-file config/planner_node.yaml -p scenario:=moderate

A thin wrapper around :class:`sim_ros.signal_control.SignalControl` (the same planner the
in-process runs use: modified Webster cycle, demand recursion, splits; see
docs/SIGNALS.md).  It reads the turning ratios and historical demands of the scenario's
demand table, publishes the historical plans at start, and then, for every control cycle,
takes the intersection counts and the off-ramp flows of the section state, replans every
``signal_planning_period_s`` (``config/scenarios.yaml``) and publishes the plans in force
(``/ftc/signals/plan``, TRANSIENT_LOCAL: cycle, 5 greens, dominant phase, estimated
demands).  A plan message answers one state time; a new plan carries a new
``planned_at_s``.  A state it has already answered (the simulator re-sends while it waits)
gets the same plan again.

It follows the simulator's runs: each new run's scenario message (``/ftc/scenario``,
latched) starts the planner afresh (historical plans, a new demand estimate), so one
planner serves run after run.  A run whose seed, demand factor, duration or control period
is not that of the planner's ``scenario`` and ``seed`` is refused with an error naming
them, and gets no plans: they would be for other demands.  Replanning keeps the run's
schedule, every ``signal_planning_period_s`` from time 0, also for a planner started (or
restarted) in the middle of a run.
"""
from __future__ import annotations

import math
from pathlib import Path

from rclpy.node import Node

from ftc_contracts.config import ConfigError
from ftc_contracts.ros import codec
from ftc_contracts.ros import interfaces as itf
from ftc_contracts.ros.cycles import ByCycle
from ftc_contracts.ros.node import (SubscriberGate, declare, decoded, default_sim_time,
                                    publishers, run_node, subscribe, usage)
from sim_ros.network import NetworkBuildError, load_network_spec
from sim_ros.runner import RunSetup, signal_control
from sim_ros.scenario import load_scenarios, realise

PARAMETERS = (
    ('scenario', 'high_incident', 'Scenario name in scenarios.yaml (demand level, network).'),
    ('seed', 1, 'Seed of the run (its demand factor).'),
    ('scenarios_file', '', 'Alternative scenarios.yaml; empty: the shipped one.'),
    ('wait_for_subscribers', 0, 'Answer no state until the plan topic has this many '
                                'matched subscribers (or wait_timeout_s has passed).'),
    ('wait_timeout_s', 60.0, 'Wall seconds wait_for_subscribers waits at most.'),
)


class PlannerNode(Node):
    """The signal planner node (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('ftc_signal_planner', **kwargs)
        values = declare(self, PARAMETERS)
        default_sim_time(self)          # on the simulator's /clock, as its params file has it
        self.book = load_scenarios(Path(values['scenarios_file']) if values['scenarios_file']
                                   else None)
        self.plan = realise(self.book.get(values['scenario']), values['seed'])
        self.spec = load_network_spec(self.plan.scenario.network, self.book.networks_file)
        self.replans = 0
        #: runs refused for another scenario (their seed, demand factor, ...)
        self.refused_runs = 0
        self._serving = True
        self._pub = publishers(self, [itf.SIGNAL_PLAN])[itf.SIGNAL_PLAN.name]
        self._gate = SubscriberGate(self, [self._pub], values['wait_for_subscribers'],
                                    values['wait_timeout_s'])
        self._new_run()
        subscribe(self, [(itf.SECTION_STATE, self._on_sections),
                         (itf.INTERSECTION_STATE, self._on_intersections),
                         (itf.SCENARIO, self._on_scenario)])
        self.get_logger().info(f'{len(self.signals.state)} intersections, replanning every '
                               f'{self.signals.period_s:g} s')

    def _new_run(self) -> None:
        """Start afresh: the historical plans, a new demand estimate, nothing answered."""
        self.signals = signal_control(RunSetup(self.plan, self.book), self.spec)
        if self.signals is None:
            raise ConfigError(f"scenario {self.plan.scenario.name!r}: signal_control is not "
                              "'planner' or the network has no intersections; nothing to plan")
        self._scheduled = False
        self.planned_at_s = 0.0
        self.answered_s = -1.0
        #: the section and intersection states of each cycle, until it is planned
        self._sections, self._inters = ByCycle(), ByCycle()
        self._last_rows = codec.plan_rows(0.0, 0.0, self.signals.state)
        # the historical plans, not gated: the topic keeps its latest message for late
        # joiners, and the simulator's first cycle waits for them
        self._pub.publish(itf.SIGNAL_PLAN.layout.to_msg(self._last_rows))

    def _on_scenario(self, msg) -> None:
        info = decoded(self, itf.SCENARIO, msg, lambda rows: codec.scenario_from_row(rows[0]))
        if info is None:
            return
        differs = self._differences(info)
        if differs:
            self._serving = False
            self.refused_runs += 1
            sc = self.plan.scenario
            self.get_logger().error(
                f"the simulator's run ({'; '.join(differs)}) is not this planner's "
                f"(parameters 'scenario' {sc.name!r}, 'seed' {self.plan.seed}): its plans "
                'would be for other demands, so it plans nothing for that run; start it '
                "with the simulator's scenario and seed")
            return
        if self._serving and self.answered_s < 0:
            return     # fresh already (the run's latched message at start-up)
        self._serving = True
        self._new_run()

    def _differences(self, info: codec.ScenarioInfo) -> list[str]:
        """What of the simulator's run differs from the planner's scenario and seed."""
        sc, settings = self.plan.scenario, self.book.settings
        mine = {'seed': self.plan.seed, 'demand factor': self.plan.demand_factor,
                'duration_s': sc.duration_s, 'control_period_s': settings.control_period_s}
        theirs = {'seed': info.seed, 'demand factor': info.demand_factor,
                  'duration_s': info.duration_s, 'control_period_s': info.control_period_s}
        return [f'{k} {theirs[k]:g}, the planner\'s {mine[k]:g}' for k in mine
                if not math.isclose(float(theirs[k]), float(mine[k]), abs_tol=1e-9)]

    def _on_sections(self, msg) -> None:
        readings = decoded(self, itf.SECTION_STATE, msg,
                           lambda rows: codec.readings_from_rows(rows)[0])
        if readings:
            self._sections.put(readings[0].time_s, readings)
            self._try_plan(readings[0].time_s)

    def _on_intersections(self, msg) -> None:
        inters = decoded(self, itf.INTERSECTION_STATE, msg, codec.intersections_from_rows)
        if inters:
            self._inters.put(inters[0].time_s, inters)
            self._try_plan(inters[0].time_s)

    def _try_plan(self, t: float) -> None:
        if not self._serving:
            self._sections.pop(t, None)
            self._inters.pop(t, None)
            return
        if t <= self.answered_s:
            if t == self.answered_s:  # a re-sent state: the same answer again
                self._publish()
            self._sections.pop(t, None)
            self._inters.pop(t, None)
            return
        if t not in self._sections or t not in self._inters:
            return
        sections, inters = self._sections.pop(t), self._inters.pop(t)
        if not self._scheduled:    # the run's schedule: every period from time 0
            period = self.signals.period_s
            self.signals.begin(math.floor(t / period + 1e-9) * period)
            self._scheduled = True
        if self.signals.observe(t, sections, inters):
            self.planned_at_s = t
            self.replans += 1
        self.answered_s = t
        self._last_rows = codec.plan_rows(t, self.planned_at_s, self.signals.state)
        self._publish()
        self._sections.drop_before(t)
        self._inters.drop_before(t)

    def _publish(self) -> None:
        if self._gate.is_open():
            self._pub.publish(itf.SIGNAL_PLAN.layout.to_msg(self._last_rows))


def main(args=None) -> int:
    return run_node(PlannerNode, args, errors=(ConfigError, NetworkBuildError),
                    help_text=usage('signal_planner', __doc__, PARAMETERS), prog='signal_planner')


if __name__ == '__main__':
    import sys
    sys.exit(main())
