"""ROS 2 simulator node: owns SUMO (through :class:`sim_ros.runner.Episode`) and ``/clock``.

    sim --ros-args --params-file config/sim_node.yaml -p scenario:=moderate -p seed:=3

It publishes ``/clock`` every simulation step (or every ``clock_period_s``); every control
cycle the section and intersection state and
``/diagnostics``, and applies the signal plans and the checked freeway commands
(:func:`ftc_contracts.ros.codec.check_commands`) it receives, by the rules of
:mod:`sim_ros.command_inbox`; at the start it publishes the
layout and the scenario, at the end the run's metrics.  Parameter ``mode``: ``lockstep``
(the default; the same seed gives the same run as the in-process runner) or
``free_running``.  Units as in the field names of :mod:`ftc_contracts.ros.interfaces`.
See docs/INTERFACES.md.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
import tempfile
import time

from rclpy.node import Node

from ftc_contracts.config import ConfigError
from ftc_contracts.files import json_text, make_folder, write_text_atomic
from ftc_contracts.ros import codec
from ftc_contracts.ros import interfaces as itf
from ftc_contracts.ros.node import (SubscriberGate, declare, publishers, run_node,
                                    spin_until_stopped, subscribe, usage)
from sim_ros.command_inbox import CommandInbox
from sim_ros.network import NetworkBuildError
from sim_ros.runner import Episode, RunSetup, apply_commands
from sim_ros.scenario import load_scenarios, realise
from sim_ros.sumo_seam import SimulationError, seed_problem

MODES = ('lockstep', 'free_running')


@dataclass(frozen=True)
class SimNodeConfig:
    """The simulator node's parameters (the timeouts and periods in wall seconds, but
    ``clock_period_s``, in simulated seconds)."""

    scenario: str
    seed: int
    scenarios_file: str
    mode: str
    command_timeout_s: float
    startup_timeout_s: float
    resend_period_s: float
    real_time_factor: float
    wait_for_subscribers: int
    result_file: str
    clock_period_s: float

    def __post_init__(self):
        if seed_problem(self.seed):
            raise ConfigError(f"parameter 'seed' {seed_problem(self.seed)}")
        if self.mode not in MODES:
            raise ConfigError(f"parameter 'mode': {self.mode!r} is not one of {MODES}")
        for name in ('command_timeout_s', 'startup_timeout_s', 'resend_period_s'):
            if not getattr(self, name) > 0:
                raise ConfigError(f"parameter {name!r} must be > 0, got {getattr(self, name)}")
        if not (math.isfinite(self.clock_period_s) and self.clock_period_s >= 0):
            raise ConfigError(f"parameter 'clock_period_s' must be >= 0, got "
                              f"{self.clock_period_s}")
        if not self.real_time_factor >= 0:
            raise ConfigError(f"parameter 'real_time_factor' must be >= 0, got "
                              f'{self.real_time_factor}')


PARAMETERS = (
    ('scenario', 'high_incident', 'Scenario name in scenarios.yaml.'),
    ('seed', 1, 'Seed of the run (demand draw, SUMO, incident).'),
    ('scenarios_file', '', 'Alternative scenarios.yaml; empty: the shipped one.'),
    ('mode', 'lockstep', "'lockstep' (wait for the commands of every cycle) or "
                         "'free_running'."),
    ('command_timeout_s', 10.0, 'Lockstep: wall seconds to wait for commands before the '
                                'fail-safe.'),
    ('startup_timeout_s', 60.0, 'Lockstep: wall seconds to wait, before the first cycle, '
                                'for the first plan and the subscribers (the commands of '
                                'every cycle, the first included: command_timeout_s).'),
    ('resend_period_s', 1.0, 'Lockstep: re-send the state this often (wall s) while '
                             'waiting.'),
    ('real_time_factor', 1.0, 'Free running: simulated seconds per wall second; 0 = as '
                              'fast as possible.'),
    ('wait_for_subscribers', 0, 'Before the first cycle, wait (up to startup_timeout_s) '
                                'until the section state has this many subscribers.'),
    ('result_file', '', "Write the run's metrics as JSON to this file at the end."),
    ('clock_period_s', 0.0, 'Publish /clock every this many simulated seconds, a multiple '
                            'of the simulation step; 0: every step (0.5 s).'),
)


class SimNode(Node):
    """The simulator node (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('ftc_sim', **kwargs)
        self.config = SimNodeConfig(**declare(self, PARAMETERS))
        c = self.config
        book = load_scenarios(Path(c.scenarios_file) if c.scenarios_file else None)
        self.plan = realise(book.get(c.scenario), c.seed)
        check_clock_period(c.clock_period_s, book.settings.step_length_s)
        if c.result_file:       # found out now, not after the run
            check_result_file(Path(c.result_file))
        self.episode = Episode(RunSetup(self.plan, book)).open()
        layout = self.episode.sim.layout
        self.sections = codec.sections_from_rows(codec.layout_rows(layout))
        self.freeway_kmh = float(layout.freeway_speed_kmh)
        self.expect_plans = (book.settings.signal_control == 'planner'
                             and bool(layout.intersections))
        sim = self.episode.sim
        #: the cycle's commands and plan as received and checked, the actuators in force
        #: and the fault counters
        self.inbox = CommandInbox(
            self.sections, self.freeway_kmh, lambda: self.episode.time_s,
            lambda i, cycle_s, greens: sim.check_signal_plan(
                i, cycle_s, greens, min_green_s=sim.settings.min_green_s),
            lockstep=c.mode == 'lockstep', logger=self.get_logger())
        #: wall time spent waiting for plans and commands, and simulating, s
        self.wait_s = self.simulate_s = 0.0
        self.finished = False
        self.result = None
        self._started = False
        self._state_msgs: list = []

        self._pubs = publishers(self, (itf.CLOCK_TOPIC, itf.LAYOUT, itf.SCENARIO,
                                       itf.SECTION_STATE, itf.INTERSECTION_STATE,
                                       itf.METRICS, itf.FREEWAY_SPEEDS, itf.DIAGNOSTICS))
        self._speed_bins_sent = 0
        subscribe(self, [(itf.SECTION_COMMANDS, self._on_sections),
                         (itf.CORRIDOR_COMMANDS, self._on_corridor),
                         (itf.SIGNAL_PLAN, self._on_plan)])
        self._publish_rows(itf.LAYOUT, codec.layout_rows(layout))
        self._publish_rows(itf.SCENARIO, [codec.scenario_row(self.plan, book.settings,
                                                             self.freeway_kmh)])
        self._publish_clock()
        self._waiting_since = time.monotonic()
        self._last_send = self._waiting_since
        self._listeners = SubscriberGate(self, [self._pubs[itf.SECTION_STATE.name]],
                                         c.wait_for_subscribers, c.startup_timeout_s)
        period = book.settings.control_period_s
        if c.mode == 'lockstep':
            self.create_timer(0.02, self._lockstep_tick)
        else:
            wall = period / c.real_time_factor if c.real_time_factor > 0 else 0.001
            self.create_timer(wall, self._free_tick)
        self.get_logger().info(
            f'{c.mode}: scenario {self.plan.scenario.name} seed {c.seed}, '
            f'{len(self.sections)} sections, signal planner '
            f'{"expected" if self.expect_plans else "not used"}')

    # -- publishing ---------------------------------------------------------------------
    def _publish_rows(self, topic: itf.Topic, rows) -> None:
        self._pubs[topic.name].publish(topic.layout.to_msg(rows))

    def _sim_stamp(self, msg_time) -> None:
        """Set a builtin_interfaces Time to the simulation time."""
        ns = int(round(self.episode.time_s * 1e9))
        msg_time.sec, msg_time.nanosec = ns // 10**9, ns % 10**9

    def _publish_clock(self) -> None:
        from rosgraph_msgs.msg import Clock
        msg = Clock()
        self._sim_stamp(msg.clock)
        self._pubs[itf.CLOCK_TOPIC.name].publish(msg)

    def _publish_speeds(self, final: bool = False) -> None:
        """The minutes of the speed field that have ended since the last call (at the end
        of the run, the last one too)."""
        field = self.episode.sim.speed_field()
        ended = len(field.speed_kmh) if final else int(self.episode.time_s // field.bin_s)
        for b in range(self._speed_bins_sent, min(ended, len(field.speed_kmh))):
            self._publish_rows(itf.FREEWAY_SPEEDS, codec.speed_rows(
                b * field.bin_s, field.start_m, field.length_m, field.speed_kmh[b]))
            self._speed_bins_sent = b + 1

    def _publish_state(self, sections, inters) -> None:
        self._state_msgs = [
            (itf.SECTION_STATE, codec.section_state_rows(sections, self.inbox.applied)),
            (itf.INTERSECTION_STATE, codec.intersection_rows(inters))]
        self._resend_state()
        self._publish_diagnostics()

    def _resend_state(self) -> None:
        for topic, rows in self._state_msgs:
            self._publish_rows(topic, rows)
        self._last_send = time.monotonic()

    def _publish_diagnostics(self, final: bool = False) -> None:
        """The simulator's status; ``final`` (the run's end, right after its last cycle's)
        keeps the last cycle's level: a fault in the last cycle stays WARN."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
        arr = DiagnosticArray()
        self._sim_stamp(arr.header.stamp)   # sim time, as every topic of the run
        st = DiagnosticStatus(name=self.get_fully_qualified_name(), hardware_id='sumo')
        warn, st.message, counters = self.inbox.status(final)
        st.level = DiagnosticStatus.WARN if warn else DiagnosticStatus.OK
        st.values = [KeyValue(key=k, value=str(v))
                     for k, v in [('time_s', self.episode.time_s)] + counters]
        arr.status = [st]
        self._pubs[itf.DIAGNOSTICS.name].publish(arr)

    # -- receiving (the rules: sim_ros.command_inbox) ------------------------------------
    def _on_sections(self, msg) -> None:
        if not self.finished:
            self.inbox.on_sections(msg)

    def _on_corridor(self, msg) -> None:
        if not self.finished:
            self.inbox.on_corridor(msg)

    def _on_plan(self, msg) -> None:
        if not self.finished:
            self.inbox.on_plan(msg)

    # -- applying -----------------------------------------------------------------------
    def _apply_plan(self) -> None:
        for st in self.inbox.take_plan() or ():
            self.episode.sim.set_signal_plan(st.index, st.plan.cycle_s, list(st.plan.greens_s))

    def _apply_commands(self, failsafe: bool) -> None:
        checked = self.inbox.take_commands(failsafe)
        if checked is not None:
            apply_commands(self.episode.sim, checked.commands)

    # -- stepping -----------------------------------------------------------------------
    def _step(self) -> None:
        t0 = time.monotonic()
        if self._started:
            self.wait_s += t0 - self._waiting_since
        tick_s = self.config.clock_period_s or self.episode.book.settings.step_length_s
        sections, inters = self.episode.step(lambda _t: self._publish_clock(), tick_s)
        self.simulate_s += time.monotonic() - t0
        self._publish_speeds(final=self.episode.done)
        self._publish_state(sections, inters)
        self._waiting_since = time.monotonic()
        if self.episode.done:
            self._finish()

    def _finish(self) -> None:
        self.result = self.episode.result('ros')
        row = codec.metrics_row(self.result.metrics, self.inbox.failsafe_cycles,
                                self.inbox.rejected)
        self._publish_rows(itf.METRICS, [row])
        self._publish_diagnostics(final=True)
        if self.config.result_file:
            out = dict(codec.metrics_from_row(row), scenario=self.plan.scenario.name,
                       seed=self.plan.seed,
                       wall_simulating_s=self.simulate_s, wall_waiting_s=self.wait_s,
                       density_series={str(k): v for k, v in
                                       self.result.metrics.density_series.items()})
            out['rejected_plans'] = self.inbox.rejected_plans
            out['cycles_without_plan'] = self.inbox.planless_cycles
            try:
                write_text_atomic(Path(self.config.result_file), json_text(out))
            except OSError as exc:   # the metrics are on /ftc/metrics and in the log below
                self.get_logger().error(f"parameter 'result_file': cannot write "
                                        f'{self.config.result_file} ({exc})')
        self.get_logger().info(
            f'done: {codec.metrics_line(codec.metrics_from_row(row))}'
            + f', {self.inbox.planless_cycles} cycles without a signal plan; wall '
              f'{self.simulate_s:.1f} s simulating, {self.wait_s:.1f} s waiting')
        self.episode.close()
        self.finished = True

    def _lockstep_tick(self) -> None:
        if self.finished:
            return
        now = time.monotonic()
        first = not self._started
        timeout = self.config.startup_timeout_s if first else self.config.command_timeout_s
        late = now - self._waiting_since > timeout
        if first:
            if not self._listeners.is_open():
                return
            if self.expect_plans and not self.inbox.has_plan() and not late:
                return
            if late:
                self.get_logger().warn('startup timeout: starting without everything ready')
            self._started = True
            self.get_logger().info('running')
            self._apply_plan()
            self._step()
            return
        have_plan = not self.expect_plans or self.inbox.has_plan()
        have_cmds = self.inbox.has_commands()
        if not (have_plan and have_cmds) and not late:
            if now - self._last_send > self.config.resend_period_s:
                self._resend_state()
            return
        if not have_plan:
            self.inbox.no_plan()
        self._apply_plan()
        self._apply_commands(failsafe=not have_cmds)
        self._step()

    def _free_tick(self) -> None:
        if self.finished:
            return
        if not self._started:
            self.get_logger().info('running')
        self._started = True
        self._apply_plan()
        if self.inbox.has_commands():
            self._apply_commands(failsafe=False)
        self._step()

    def destroy_node(self):
        if not self.finished:
            self.episode.close()
        return super().destroy_node()


def check_clock_period(clock_period_s: float, step_length_s: float) -> None:
    """/clock's period must be 0 (every step) or a whole number of simulation steps (s).

    Raises:
        ConfigError: Naming ``clock_period_s`` and the step (a shorter period would never
            advance the simulation).
    """
    steps = clock_period_s / step_length_s
    if clock_period_s and (steps < 1 - 1e-9 or abs(steps - round(steps)) > 1e-6):
        raise ConfigError(f"parameter 'clock_period_s' must be 0 or a multiple of the "
                          f'simulation step, {step_length_s:g} s; got {clock_period_s:g}')


def check_result_file(path: Path) -> None:
    """Make ``path``'s folder and check that a file can be written there, before the run.

    Raises:
        ConfigError: Naming ``result_file`` and why.
    """
    what = f"parameter 'result_file': {path}"
    if path.is_dir():
        raise ConfigError(f'{what} is a folder')
    make_folder(path.parent, f'{what}: its folder')
    try:
        with tempfile.TemporaryFile(dir=path.parent):
            pass
    except OSError as exc:
        raise ConfigError(f'{what}: its folder is not writable ({exc})') from exc


def spin_until_finished(node, stop, linger_s: float = 1.0) -> None:
    """Spin ``node`` until it sets ``finished`` (or ``stop`` is set), then ``linger_s``
    more wall seconds, so that the last messages are delivered."""
    spin_until_stopped(node, stop, done=lambda: node.finished)
    end = time.monotonic() + linger_s
    spin_until_stopped(node, stop, done=lambda: time.monotonic() > end)


def main(args=None) -> int:
    return run_node(SimNode, args, spin=spin_until_finished,
                    errors=(ConfigError, NetworkBuildError, SimulationError),
                    help_text=usage('sim', __doc__, PARAMETERS), prog='sim')


if __name__ == '__main__':
    import sys
    sys.exit(main())
