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
"""
from __future__ import annotations

from pathlib import Path

from rclpy.node import Node

from ftc_contracts.config import ConfigError
from ftc_contracts.ros import codec
from ftc_contracts.ros import interfaces as itf
from ftc_contracts.ros.node import (SubscriberGate, declare, decoded, publishers, run_node,
                                    subscribe, usage)
from sim_ros.network import NetworkBuildError, load_network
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
        book = load_scenarios(Path(values['scenarios_file']) if values['scenarios_file']
                              else None)
        plan = realise(book.get(values['scenario']), values['seed'])
        net = load_network(plan.scenario.network)
        self.signals = signal_control(RunSetup(plan, book, net=net), net)
        if self.signals is None:
            raise ConfigError(f"scenario {plan.scenario.name!r}: signal_control is not "
                              "'planner' or the network has no intersections; nothing to plan")
        self.signals.begin(0.0)
        self.planned_at_s = 0.0
        self.answered_s = -1.0
        self.replans = 0
        self._sections = {}
        self._inters = {}
        self._last_rows = codec.plan_rows(0.0, 0.0, self.signals.state)
        self._pub = publishers(self, [itf.SIGNAL_PLAN])[itf.SIGNAL_PLAN.name]
        self._gate = SubscriberGate(self, [self._pub], values['wait_for_subscribers'],
                                    values['wait_timeout_s'])
        subscribe(self, [(itf.SECTION_STATE, self._on_sections),
                         (itf.INTERSECTION_STATE, self._on_intersections)])
        # the historical plans, not gated: the topic keeps its latest message for late
        # joiners, and the simulator's first cycle waits for them
        self._pub.publish(itf.SIGNAL_PLAN.layout.to_msg(self._last_rows))
        self.get_logger().info(f'{len(self.signals.state)} intersections, replanning every '
                               f'{self.signals.period_s:g} s')

    def _on_sections(self, msg) -> None:
        readings = decoded(self, itf.SECTION_STATE, msg,
                           lambda rows: codec.readings_from_rows(rows)[0])
        if readings:
            self._sections[readings[0].time_s] = readings
            self._try_plan(readings[0].time_s)

    def _on_intersections(self, msg) -> None:
        inters = decoded(self, itf.INTERSECTION_STATE, msg, codec.intersections_from_rows)
        if inters:
            self._inters[inters[0].time_s] = inters
            self._try_plan(inters[0].time_s)

    def _try_plan(self, t: float) -> None:
        if t <= self.answered_s:
            if t == self.answered_s:  # a re-sent state: the same answer again
                self._publish()
            self._sections.pop(t, None)
            self._inters.pop(t, None)
            return
        if t not in self._sections or t not in self._inters:
            return
        sections, inters = self._sections.pop(t), self._inters.pop(t)
        if self.signals.observe(t, sections, inters):
            self.planned_at_s = t
            self.replans += 1
        self.answered_s = t
        self._last_rows = codec.plan_rows(t, self.planned_at_s, self.signals.state)
        self._publish()
        for old in [k for k in self._sections if k < t]:
            del self._sections[old]
        for old in [k for k in self._inters if k < t]:
            del self._inters[old]

    def _publish(self) -> None:
        if self._gate.is_open():
            self._pub.publish(itf.SIGNAL_PLAN.layout.to_msg(self._last_rows))


def main(args=None) -> int:
    return run_node(PlannerNode, args, errors=(ConfigError, NetworkBuildError),
                    help_text=usage('signal_planner', __doc__, PARAMETERS, (itf.SIGNAL_PLAN,),
                                    (itf.SECTION_STATE, itf.INTERSECTION_STATE)))


if __name__ == '__main__':
    import sys
    sys.exit(main())
