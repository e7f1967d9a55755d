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

import rclpy
from rclpy.node import Node

from ftc_ros import interface_codec as codec
from ftc_ros import interfaces as itf
from ftc_ros.node_support import declare, run_node
from sim_ros.config import ConfigError
from sim_ros.network import load_network
from sim_ros.runner import signal_control
from sim_ros.scenario import load_scenarios, realise

PARAMETERS = (
    ('scenario', 'high_incident', 'Scenario name in scenarios.yaml (demand level, network).'),
    ('seed', 1, 'Seed of the run (its demand factor).'),
    ('scenarios_file', '', 'Alternative scenarios.yaml; empty: the shipped one.'),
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
        self.signals = signal_control(plan, book, net)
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
        self._pub = self.create_publisher(itf.message_class(itf.SIGNAL_PLAN),
                                          itf.SIGNAL_PLAN.name, itf.qos_profile(itf.SIGNAL_PLAN))
        for topic, cb in ((itf.SECTION_STATE, self._on_sections),
                          (itf.INTERSECTION_STATE, self._on_intersections)):
            self.create_subscription(itf.message_class(topic), topic.name, cb,
                                     itf.qos_profile(topic))
        self._pub.publish(itf.SIGNAL_PLAN.layout.to_msg(self._last_rows))
        self.get_logger().info(f'{len(self.signals.state)} intersections, replanning every '
                               f'{self.signals.period_s:g} s')

    def _on_sections(self, msg) -> None:
        try:
            readings, _ = codec.readings_from_rows(
                itf.SECTION_STATE.layout.decode(msg, itf.SECTION_STATE.name))
        except itf.InterfaceError as exc:
            self.get_logger().error(f'ignored: {exc}')
            return
        if readings:
            self._sections[readings[0].time_s] = readings
            self._try_plan(readings[0].time_s)

    def _on_intersections(self, msg) -> None:
        try:
            inters = codec.intersections_from_rows(
                itf.INTERSECTION_STATE.layout.decode(msg, itf.INTERSECTION_STATE.name))
        except itf.InterfaceError as exc:
            self.get_logger().error(f'ignored: {exc}')
            return
        if inters:
            self._inters[inters[0].time_s] = inters
            self._try_plan(inters[0].time_s)

    def _try_plan(self, t: float) -> None:
        if t <= self.answered_s:
            if t == self.answered_s:  # a re-sent state: the same answer again
                self._pub.publish(itf.SIGNAL_PLAN.layout.to_msg(self._last_rows))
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
        self._pub.publish(itf.SIGNAL_PLAN.layout.to_msg(self._last_rows))
        for old in [k for k in self._sections if k < t]:
            del self._sections[old]
        for old in [k for k in self._inters if k < t]:
            del self._inters[old]


def main(args=None) -> int:
    from sim_ros.network import NetworkBuildError
    return run_node(PlannerNode, args, errors=(ConfigError, NetworkBuildError))


if __name__ == '__main__':
    import sys
    sys.exit(main())
