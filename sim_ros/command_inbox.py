"""What the simulator has received for the control cycle it waits on, checked on arrival.

The pure core of the simulator node's receiving side (:mod:`sim_ros.sim_node` is the thin
ROS shell around it): the section commands, the corridor command and the signal plan of
a cycle, each decoded and checked as it arrives, the rules by which a later message of the
cycle does or does not replace an earlier one, the fail-safe when the commands do not
come, and the fault counters that ``/diagnostics`` reports.

The rules, per cycle:

- a message that does not decode, mixes rows of several cycles, or fails the range and
  layout checks (:func:`ftc_contracts.ros.codec.check_half`) is rejected: logged, counted,
  and it does not replace a valid one of the cycle received before it;
- in lockstep a message stamped for another time (``time_s``) is stale: counted, ignored;
- a cycle applies the commands only when both halves came and passed; a rejected half
  keeps the last valid commands in force; neither half: the fail-safe
  (:func:`ftc_contracts.ros.codec.failsafe_commands`);
- a signal plan is checked whole by ``check_plan`` on arrival; a refused plan is counted
  once (its re-sends are not checked or counted again) and the plans in force stay; the
  re-send of the plan in force is not applied again.

Speeds in km/h, times in simulated seconds, as in :mod:`ftc_contracts.ros.interfaces`.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
import math

from ftc_contracts.ros import codec
from ftc_contracts.ros import interfaces as itf

#: A command received for this cycle but rejected: the cycle is answered, nothing applies.
REJECTED = object()


class CommandInbox:
    """The commands and the plan received for the cycle at ``time_s()``, and the actuators
    in force.

    Args:
        sections: The layout's sections (:func:`codec.sections_from_rows`).
        freeway_kmh: The freeway's posted speed, km/h: every limit's value before the
            first command.
        time_s: The simulation time now, s (the cycle the node waits on).
        check_plan: ``check_plan(intersection, cycle_s, greens_s)`` raises ``ValueError``
            for a plan the simulator cannot apply (names what is wrong).
        lockstep: Lockstep (commands stamped for another time are stale) or free running
            (the last command received applies, whatever its stamp).
        logger: Where rejections and fail-safes are logged (``debug``, ``warning`` and
            ``error``: a ``logging.Logger`` or an rclpy logger).
    """

    def __init__(self, sections: Sequence, freeway_kmh: float, time_s: Callable[[], float],
                 check_plan: Callable[[int, float, list], None], lockstep: bool, logger):
        self.sections = list(sections)
        self.freeway_kmh = float(freeway_kmh)
        self._time_s = time_s
        self._check_plan = check_plan
        self.lockstep = lockstep
        self.log = logger
        #: the actuators in force per section index, the upstream sign's limit (km/h) and
        #: the incident LC advice
        self.applied = {s.index: codec.Actuators(self.freeway_kmh) for s in self.sections}
        self.upstream_kmh = self.freeway_kmh
        self.incident_lc = False
        self.failsafe_cycles = self.rejected = self.rate_limited = self.stale = 0
        self.rejected_plans = 0   # signal plans refused (malformed, or not for this network)
        #: cycles that ran on the plans in force because no plan came for them
        self.planless_cycles = 0
        self.last_error = ''
        #: the fault counters of the last status (WARN while they grow)
        self._faults_reported = self._faults_before_last = (0, 0, 0, 0)
        #: the last plan applied and the last refused, (planned_at, states): re-sends of
        #: either are neither applied again nor counted again
        self._plan_applied: tuple | None = None
        self._plan_refused: tuple | None = None
        self._pending_plan = None
        self._pending_sections = self._pending_corridor = None

    # -- receiving ----------------------------------------------------------------------
    def on_sections(self, msg) -> None:
        """A section-commands message (``Float64MultiArray``) arrived."""
        rows = self._received(itf.SECTION_COMMANDS, msg)
        if rows is not None and rows is not REJECTED and not self._passes(rows, None):
            rows = REJECTED
        if rows is not None and not _keeps(self._pending_sections, rows):
            self._pending_sections = rows

    def on_corridor(self, msg) -> None:
        """A corridor-command message arrived."""
        rows = self._received(itf.CORRIDOR_COMMANDS, msg)
        if rows is not None and rows is not REJECTED and not self._passes(None, rows[0]):
            rows = REJECTED
        if rows is not None and not _keeps(self._pending_corridor, rows):
            self._pending_corridor = rows if rows is REJECTED else rows[0]

    def on_plan(self, msg) -> None:
        """A signal-plan message arrived."""
        try:
            rows = itf.SIGNAL_PLAN.layout.decode(msg, itf.SIGNAL_PLAN.name)
            t, planned_at, states = codec.signal_states_from_rows(rows)
        except itf.InterfaceError as exc:
            self.last_error = str(exc)
            self.rejected_plans += 1
            self.log.error(f'rejected signal plan: {exc}')
            return
        if self.lockstep and abs(t - self._time_s()) > 1e-6:
            return
        plan = (planned_at, states)
        if plan not in (self._plan_applied, self._plan_refused) and not self._plan_passes(plan):
            self._plan_refused = plan       # counted once: its re-sends are not checked again
        if plan == self._plan_refused:      # a plan came for the cycle: those in force stay,
            if self._pending_plan is None:  # and a valid one of the cycle is kept
                self._pending_plan = REJECTED
            return
        self._pending_plan = plan

    def _received(self, topic: itf.Topic, msg):
        """The rows of a command for this cycle, REJECTED, or None (stale)."""
        try:
            rows = topic.layout.decode(msg, topic.name)
        except itf.InterfaceError as exc:
            self._reject(str(exc))
            return REJECTED
        times = sorted({r['time_s'] for r in rows})
        if len(times) > 1:   # one message answers one cycle
            self._reject(f"{topic.name}: field 'time_s': rows of several cycles {times}")
            return REJECTED
        if self._current_time(rows, topic) or not self.lockstep:
            return rows
        return None

    def _current_time(self, rows, topic: itf.Topic) -> bool:
        t = rows[0]['time_s'] if rows else math.nan
        now = self._time_s()
        if abs(t - now) > 1e-6:
            self.stale += 1
            self.log.debug(f'{topic.name}: stale time_s {t} (now {now})')
            return False
        return True

    def _reject(self, error: str) -> None:
        self.rejected += 1
        self.last_error = error
        self.log.error(f'rejected command: {error}; the last valid commands stay')

    def _passes(self, section_rows, corridor) -> bool:
        """True when one command message passes the range and layout checks on its own
        (:func:`codec.check_half`); else it is rejected (logged, counted), so that a
        command out of range after a valid one of the cycle does not replace it, as a
        malformed one does not."""
        try:
            codec.check_half(section_rows, corridor, self.sections, self.applied,
                             self.freeway_kmh, self.upstream_kmh)
        except itf.InterfaceError as exc:
            self._reject(str(exc))
            return False
        return True

    def _plan_passes(self, plan) -> bool:
        """True when every intersection's plan of a plan message passes ``check_plan``;
        else the message is refused whole (logged, counted), on arrival, so that a bad
        plan after a valid one of the cycle does not replace it."""
        try:
            for st in plan[1]:
                self._check_plan(st.index, st.plan.cycle_s, list(st.plan.greens_s))
        except ValueError as exc:
            self.last_error = f'{itf.SIGNAL_PLAN.name}: {exc}'
            self.rejected_plans += 1
            self.log.error(f'signal plan not applied: {self.last_error}; the plans in '
                           'force stay')
            return False
        return True

    # -- the cycle ----------------------------------------------------------------------
    def has_plan(self) -> bool:
        """A plan message came for this cycle (valid or refused)."""
        return self._pending_plan is not None

    def has_commands(self) -> bool:
        """Both halves of the freeway commands came for this cycle (valid or rejected)."""
        return self._pending_sections is not None and self._pending_corridor is not None

    def no_plan(self) -> None:
        """The cycle runs without a plan of its own: the plans in force stay."""
        self.planless_cycles += 1
        self.log.warning(f'no signal plan for t = {self._time_s():g} s: the plans in '
                         'force stay')

    def take_plan(self) -> list | None:
        """The per-intersection signal states (:func:`codec.signal_states_from_rows`) to
        apply now, or None (none came, it was refused, or it is the plan in force);
        clears the cycle's plan."""
        plan, self._pending_plan = self._pending_plan, None
        if plan is None or plan is REJECTED or plan == self._plan_applied:   # or a re-send
            return None
        self._plan_applied = plan
        return list(plan[1])

    def take_commands(self, failsafe: bool) -> codec.CheckedCommands | None:
        """The checked commands to apply now, or None (a half was rejected: the last valid
        commands stay); ``failsafe``: the cycle's commands did not all come, so the
        fail-safe. Clears the cycle's commands and takes the result as the actuators in
        force."""
        secs, corr = self._pending_sections, self._pending_corridor
        self._pending_sections = self._pending_corridor = None
        if failsafe:
            self.failsafe_cycles += 1
            missing = [t.name for t, got in ((itf.SECTION_COMMANDS, secs),
                                             (itf.CORRIDOR_COMMANDS, corr)) if got is None]
            self.last_error = (f'no {" and no ".join(missing)} for t = '
                               f'{self._time_s():g} s (a cycle needs both): fail-safe')
            self.log.warning(self.last_error)
            return self._in_force(codec.failsafe_commands(
                self.sections, self.applied, self.freeway_kmh, self.upstream_kmh))
        if secs is None or corr is None or REJECTED in (secs, corr):
            return None  # a rejected command: keep the last valid ones
        try:
            checked = codec.check_commands(secs, corr, self.sections, self.applied,
                                           self.freeway_kmh, self.upstream_kmh)
        except itf.InterfaceError as exc:
            self._reject(str(exc))
            return None
        return self._in_force(checked)

    def _in_force(self, checked: codec.CheckedCommands) -> codec.CheckedCommands:
        self.applied = dict(checked.applied)
        self.upstream_kmh = checked.upstream_kmh
        self.incident_lc = checked.incident_lc_advice
        for note in checked.notes:
            self.rate_limited += 1
            self.log.warning(note)
        return checked

    # -- reporting ----------------------------------------------------------------------
    def faults(self) -> tuple[int, int, int, int]:
        """(fail-safe cycles, rejected commands, rejected plans, cycles without a plan)."""
        return (self.failsafe_cycles, self.rejected, self.rejected_plans,
                self.planless_cycles)

    def status(self, final: bool = False) -> tuple[bool, str, list[tuple[str, int]]]:
        """(warn, message, counters by name) of a ``/diagnostics`` status (:func:`health`),
        one per cycle; ``final`` (the run's end, right after its last cycle's status)
        keeps the last cycle's level: a fault in the last cycle stays WARN."""
        faults = self.faults()
        before = self._faults_before_last if final else self._faults_reported
        warn, message = health(before, faults, self.last_error)
        if not final:
            self._faults_before_last, self._faults_reported = self._faults_reported, faults
        return warn, message, [
            ('failsafe_cycles', self.failsafe_cycles), ('rejected_commands', self.rejected),
            ('rate_limited', self.rate_limited), ('stale_commands', self.stale),
            ('rejected_plans', self.rejected_plans),
            ('cycles_without_plan', self.planless_cycles)]


def health(before: tuple[int, ...], now: tuple[int, ...], last_error: str) -> tuple[bool, str]:
    """(warn, message) of the simulator's /diagnostics status, from its fault counters
    (fail-safe cycles, rejected commands, rejected plans, cycles without a plan) at the last
    status and now: WARN with the last error while a counter grew since the last status
    (the cycle in which it happened), OK again once a cycle passes without a fault, its
    message then naming the last error the counters keep."""
    if now != before:
        return True, last_error or 'running'
    return False, f'running (last fault: {last_error})' if last_error else 'running'


def _keeps(pending, received) -> bool:
    """True when a valid command already received for this cycle stays: a malformed one
    (REJECTED) that comes after it does not replace it."""
    return received is REJECTED and pending is not None and pending is not REJECTED
