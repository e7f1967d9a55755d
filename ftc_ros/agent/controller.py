"""The Q-learning FTC agent as a runner controller: readings in, section commands out.

Yuan and Ioannou, subsection "Freeway Traffic Control Agent".  :class:`QLearningController`
implements the :class:`ftc_contracts.control.Controller` protocol on the plain readings alone (no
simulator import), so the same code runs in training workers, evaluation runs and behind a
ROS node.  Per 30 s cycle and section: :func:`build_observation`, a greedy or
epsilon-greedy choice, :func:`action_command`; when learning, :func:`section_reward` and
the transitions; then the most upstream sign's v0 and L0
(:class:`ftc_ros.agent.upstream_vsl.UpstreamVsl`).  :func:`load_controller` builds it from
``config/agent.yaml``.

Units: speed km/h, flows veh/h, density veh/km, queue m, time s.  See docs/AGENT.md
("One control cycle").
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
import dataclasses
import math
from pathlib import Path

from ftc_contracts.control import Commands, ControlLayout, SectionCommand
from ftc_contracts.readings import IntersectionReading, SectionReading
from ftc_contracts.signals import IntersectionSignalState
from ftc_ros.agent.config import AgentConfig
from ftc_ros.agent.mdp import (ACTIONS, SPEED_LIMIT_MAX_KMH, SPEED_LIMIT_MIN_KMH,
                               SPEED_LIMIT_STEP_KMH, SectionObservation, apply_vsl,
                               available_actions, desired_density, dominant_phase_ahead, reward)
from ftc_ros.agent.qlearning import QAgent, Transition
from ftc_ros.agent.upstream_vsl import UpstreamVsl, incident_persists

from .config import load_agent_config
from .qtable_io import load_qtable


def build_observation(reading: SectionReading, signal: IntersectionSignalState | None,
                      intersection: IntersectionReading | None = None) -> SectionObservation:
    """Observation of section i from its reading and intersection k's signal state.

    Args:
        reading: The section's detector reading over the last cycle.
        signal: Signal state of the intersection beside the section, or None (the arterial
            fields are then None: only usable by an uncoordinated spec).
        intersection: That intersection's reading: n_p is the phase with the most green
            over the next cycle (its ``green_ahead_s``).  None, or a reading without
            ``green_ahead_s``: n_p is the plan's dominant phase (longest green of the plan).
    """
    if signal is None:
        arterial = dict(dominant_phase=None, demand_e_veh_h=None, demand_s_veh_h=None,
                        demand_w_veh_h=None, demand_n_veh_h=None)
    else:
        est = signal.estimated
        ahead = dominant_phase_ahead(intersection.green_ahead_s) if intersection else None
        arterial = dict(dominant_phase=ahead or int(signal.plan.dominant_phase),
                        demand_e_veh_h=float(est['E']), demand_s_veh_h=float(est['S']),
                        demand_w_veh_h=float(est['W']), demand_n_veh_h=float(est['N']))
    return SectionObservation(density_veh_km=float(reading.density_veh_km),
                              net_flow_veh_h=float(reading.net_flow_veh_h),
                              onramp_queue_m=float(reading.onramp_queue_m),
                              closed_lanes=min(1, int(reading.closed_lanes)), **arterial)


def mean_travel_time_s(reading: SectionReading) -> float | None:
    """Mean travel time T_t of the vehicles that crossed the section this cycle, s."""
    times = reading.travel_times_s
    return sum(times) / len(times) if times else None


def section_demand_veh_h(reading: SectionReading) -> float:
    """The demand d of rho*, veh/h: the mainline flow arriving at the section (q_i) plus the
    vehicles that joined its on-ramp, counted upstream of the ramp's storage (so it does not
    depend on what the meter lets through).  See docs/AGENT.md ("Reward and learning")."""
    return float(reading.inflow_veh_h) + float(reading.onramp_arrivals_veh_h)


def section_reward(reading: SectionReading, config: AgentConfig) -> float | None:
    """Reward R in [0, 1] of the cycle the reading covers (at most 1 without
    ``config.reward_clip_at_zero``), or None when the demand d
    (:func:`section_demand_veh_h`) is 0.

    rho* uses C_b for the incident while the section reports a closed lane, else the
    no-incident capacity; see docs/AGENT.md.
    """
    demand = section_demand_veh_h(reading)
    if demand <= 0:
        return None
    rho_star = desired_density(demand, config.bottleneck_capacity_veh_h(reading.closed_lanes),
                               config.free_flow_speed_kmh)
    return reward(float(reading.density_veh_km), float(reading.onramp_queue_m),
                  mean_travel_time_s(reading), float(reading.length_m) / 1000.0,
                  config.free_flow_speed_kmh, rho_star, config.reference_queue_m,
                  clip_at_zero=config.reward_clip_at_zero)


def due_reward(previous, reading: SectionReading, warmup_s: float,
               config: AgentConfig) -> float | None:
    """Reward owed to the section's last decision, or None when there is none to learn.

    Args:
        previous: (state, action(s), decided at (s)) of the last decision, or None.
        reading: The reading of the cycle that decision acted on.
        warmup_s: Decisions taken before this time (s) are not learnt.
    Returns:
        None when there was no decision, it was taken in the warm-up, or the section had
        no demand (:func:`section_reward`); else R.
    """
    if previous is None or previous[2] + 1e-9 < warmup_s:
        return None
    return section_reward(reading, config)


def snap_speed_limit_kmh(speed_kmh: float) -> float:
    """Nearest speed limit on the VSL grid {60, 70, ..., 100} km/h."""
    if not math.isfinite(speed_kmh):
        return SPEED_LIMIT_MAX_KMH
    steps = round((speed_kmh - SPEED_LIMIT_MIN_KMH) / SPEED_LIMIT_STEP_KMH)
    return min(SPEED_LIMIT_MAX_KMH,
               max(SPEED_LIMIT_MIN_KMH, SPEED_LIMIT_MIN_KMH + steps * SPEED_LIMIT_STEP_KMH))


def action_command(action: int, current_limit_kmh: float, has_onramp: bool) -> SectionCommand:
    """SectionCommand of joint action ``action`` from the current limit (km/h).

    Ramp red time (s) and LC advice only with an on-ramp; None leaves them unchanged.
    """
    a = ACTIONS[action]
    return SectionCommand(speed_limit_kmh=apply_vsl(current_limit_kmh, a),
                          ramp_red_s=a.red_s if has_onramp else None,
                          lc_advice=a.lc_on if has_onramp else None)


#: The SectionCommand fields a fallback law may set.
FALLBACK_FIELDS = ('speed_limit_kmh', 'ramp_red_s', 'lc_advice')


def with_fallback(command: SectionCommand, law: SectionCommand | None,
                  fields: Sequence[str]) -> SectionCommand:
    """``command`` with the named fields ('speed_limit_kmh', 'ramp_red_s', 'lc_advice')
    taken from the fallback law's command ``law`` where it sets them (None: ``command``)."""
    if law is None:
        return command
    changes = {f: getattr(law, f) for f in fields if getattr(law, f) is not None}
    return dataclasses.replace(command, **changes) if changes else command


def released(command: SectionCommand | None) -> bool:
    """Whether a law's section command leaves the section uncontrolled: no limit below
    the top one (100 km/h) and no ramp red."""
    if command is None:
        return True
    limit, red = command.speed_limit_kmh, command.ramp_red_s
    return (limit is None or limit >= SPEED_LIMIT_MAX_KMH) and not (red or 0.0) > 0.0


class FallbackScope:
    """Where a deployed agent may take its fallback law's command (``agent.fallback_scope``).

    'always': every section, every cycle.  'incident': over an incident episode
    (:func:`~ftc_ros.agent.upstream_vsl.incident_persists`: from the closure until its
    queue has cleared), and after it in each section until the law's own command there is
    released (:func:`released`), so the agent takes over from a section the law has let
    go of.  The episode is tracked for either scope; :attr:`incident` tells whether it is on.

    Args:
        scope: 'always' or 'incident'.
        critical_density_veh_km_lane: The density per lane at which a section is queued,
            veh/km/lane (``upstream_vsl.critical_density_veh_km_lane``).
    """

    def __init__(self, scope: str, critical_density_veh_km_lane: float):
        self.scope = scope
        self.critical_density_veh_km_lane = float(critical_density_veh_km_lane)
        self._lanes: dict[int, int] = {}
        self.incident = False
        self._engaged: set[int] = set()

    def reset(self, layout: ControlLayout) -> None:
        """Start a run on ``layout``'s sections, with no episode on."""
        self._lanes = {s.index: s.lanes for s in layout.sections}
        self.incident = False
        self._engaged = set()

    def update(self, sections: Sequence[SectionReading]) -> bool:
        """Track the episode over one cycle's readings; returns :attr:`incident`.

        Raises:
            ValueError: A section the layout given to :meth:`reset` does not know.
        """
        for r in sections:
            if r.index not in self._lanes:
                raise ValueError(f'section {r.index} is not in the layout given to reset()')
        self.incident = incident_persists(
            self.incident, [r.density_veh_km for r in sections],
            [self._lanes[r.index] for r in sections], [r.closed_lanes for r in sections],
            self.critical_density_veh_km_lane)
        return self.incident

    def allows(self, index: int, law: SectionCommand | None) -> bool:
        """Whether section ``index`` may take the law's command ``law`` this cycle; call it
        once per section and cycle, after :meth:`update` (it engages the section over an
        episode, and lets it go at the cycle whose ``law`` is released)."""
        if self.scope == 'always':
            return True
        if self.incident:
            self._engaged.add(index)
            return True
        if index not in self._engaged:
            return False
        if released(law):
            self._engaged.discard(index)  # this cycle still takes the released command
        return True


class QLearningController:
    """Runner controller driven by a :class:`QAgent` (one table shared by all sections).

    Args:
        agent: The agent; its table's spec defines the state, its injected generator is the
            only randomness (exploration).
        config: Agent parameters (v_f, w_r, C_b; the upstream sign, which it commands
            when ``config.upstream_vsl.enabled``, the default).
        learning: Explore (epsilon-greedy) and record transitions; False: greedy, no
            records.
        learn_online: Also apply each transition to the table as it is recorded (requires
            ``learning``).
        fallback: A runner controller (the feedback law or ALINEA, ``agent.fallback``)
            whose section command, the fields it sets, is taken in deployment where the
            state has no action tried at least ``max(1, config.deploy_min_visits)`` times.
            It is stepped every cycle and told what each section was given (its
            ``follow``).  Not used while learning.  With ``config.fallback_scope``
            'incident' it is taken only over an incident episode
            (:func:`~ftc_ros.agent.upstream_vsl.incident_persists`) and, after it, in each
            section until the law's own command there is released (:func:`released`).

    Attributes:
        transitions: Transitions recorded since the last :meth:`reset`, in recording order
            (cycle by cycle, sections in reading order).
        rewards: Their rewards, same order.
        name: 'ql_coordinated', or 'ql_uncoordinated' without the arterial variables.
    """

    def __init__(self, agent: QAgent, config: AgentConfig, *, learning: bool = False,
                 learn_online: bool = False, fallback=None):
        if learn_online and not learning:
            raise ValueError('learn_online requires learning=True')
        self.agent = agent
        self.config = config
        self.learning = learning
        self.learn_online = learn_online
        self.fallback = fallback
        self.spec = agent.table.spec
        self.name = 'ql_coordinated' if self.spec.include_arterial else 'ql_uncoordinated'
        self.transitions: list[Transition] = []
        self.rewards: list[float] = []
        self._onramp: dict[int, bool] = {}
        self._beside: dict[int, int] = {}
        self._warmup_s = 0.0
        self._limits: dict[int, float] = {}
        self._previous: dict[int, tuple[tuple[int, ...], int, float]] = {}
        self._lanes: dict[int, int] = {}
        self._scope = FallbackScope(config.fallback_scope,
                                    config.upstream_vsl.critical_density_veh_km_lane)
        up = config.upstream_vsl
        self.upstream = UpstreamVsl(
            up, free_flow_speed_kmh=config.free_flow_speed_kmh,
            capacity_no_incident_veh_h=config.capacity_no_incident_veh_h,
            capacity_incident_veh_h=config.capacity_incident_veh_h,
            capacity_drop_factor=config.capacity_drop_factor) if up.enabled else None

    def reset(self, layout: ControlLayout) -> None:
        """Start an episode: the sections (on-ramps, intersections beside, lanes) and the
        warm-up.  Clears the recorded transitions and the per-section memory."""
        self._onramp = {s.index: s.has_onramp for s in layout.sections}
        self._beside = {s.index: s.intersection for s in layout.sections}
        self._lanes = {s.index: s.lanes for s in layout.sections}
        if self.upstream is not None:
            self.upstream.reset()
        self._warmup_s = layout.warmup_s
        if self.fallback is not None:
            self.fallback.reset(layout)
        self._limits = {}
        self._previous = {}
        self._scope.reset(layout)
        self.transitions = []
        self.rewards = []

    def act(self, time_s: float, sections: Sequence[SectionReading],
            intersections: Sequence[IntersectionReading] = (),
            signals: Sequence[IntersectionSignalState] = ()) -> Commands:
        """Commands for the next cycle from the readings of the one that ended at ``time_s``.

        n_p comes from the intersection readings' greens of the next cycle where they give
        them, else from the signal plan (:func:`build_observation`).

        Raises:
            ValueError: A coordinated agent without the signal state of a section's
                intersection, or a section the layout does not know.
        """
        if time_s + 1e-9 < self._warmup_s:
            # The paper's control kicks in after the warm-up; until then nothing is commanded
            # and nothing is remembered, so the first transition starts after it.
            return Commands()
        by_index: Mapping[int, IntersectionSignalState] = {s.index: s for s in signals}
        readings_by: Mapping[int, IntersectionReading] = {r.index: r for r in intersections}
        incident_episode = self._scope.update(sections)
        law = None
        if self.fallback is not None and not self.learning:
            law = self.fallback.act(time_s, sections, intersections, signals).sections
        commands = {}
        for reading in sections:
            i = reading.index
            k = self._beside.get(i, i)
            signal = by_index.get(k)
            if signal is None and self.spec.include_arterial:
                raise ValueError(f'no signal state for intersection {k} beside section {i}; '
                                 'the coordinated agent needs it')
            state = self.spec.discretise(build_observation(reading, signal, readings_by.get(k)))
            limit = self._limits.get(i)
            if limit is None:
                limit = snap_speed_limit_kmh(float(reading.speed_limit_kmh))
            available = available_actions(self._onramp[i], limit)
            if self.learning:
                self._record(i, reading, state, available)
                action = self.agent.act(state, available)
            else:
                action = self.agent.greedy(state, available, self.config.deploy_min_visits)
            command = action_command(action, limit, self._onramp[i])
            if law is not None:
                if self._scope.allows(i, law.get(i)) and not self.agent.known(
                        state, available, self.config.deploy_min_visits):
                    command = with_fallback(command, law.get(i), FALLBACK_FIELDS)
                self.fallback.follow(i, command)
            self._limits[i] = command.speed_limit_kmh
            self._previous[i] = (state, action, float(time_s))
            commands[i] = command
        incident = any(r.closed_lanes > 0 for r in sections)
        if self.upstream is None:
            return Commands(sections=commands, incident_lc_advice=incident)
        v0, l0 = self.upstream.step(sections, [self._lanes[r.index] for r in sections],
                                    incident_episode=incident_episode)
        return Commands(sections=commands, incident_lc_advice=incident, upstream_speed_kmh=v0,
                        upstream_length_m=l0)

    def _record(self, i: int, reading: SectionReading, state, available) -> None:
        previous = self._previous.get(i)
        r = due_reward(previous, reading, self._warmup_s, self.config)
        if r is None:
            return
        prev_state, prev_action, _ = previous
        tr = Transition(prev_state, prev_action, r, state, available)
        self.transitions.append(tr)
        self.rewards.append(r)
        if self.learn_online:
            self.agent.update(tr.state, tr.action, tr.reward, tr.next_state, tr.next_available)


def load_controller(table_path=None, config_path=None, *, coordinated: bool | None = None,
                    fallback=None, learning: bool = False, learn_online: bool = False,
                    seed: int = 0) -> QLearningController:
    """A controller from a saved Q-table: greedy (deployment) by default.

    Args:
        table_path: The table file; default: the agent config's table (the shipped one).
        config_path: ``agent.yaml`` to read; default: the shipped config.
        coordinated: Override the config's state (arterial variables or not).
        fallback: The law to fall back on where the table has no evidence (see
            :class:`QLearningController`); :func:`ftc_ros.registry.load_coordinated` passes
            the one ``agent.fallback`` names.
        learning, learn_online: As :class:`QLearningController` takes them (explore; and
            update the table as it runs).
        seed: Of the agent's exploration draws.

    Raises:
        QTableError: The table is missing, corrupt, or made for another state spec.
    """
    import numpy as np

    config = load_agent_config(config_path)
    if coordinated is not None:
        config = dataclasses.replace(config, coordinated=coordinated)
    loaded = load_config_table(config, table_path)
    return QLearningController(QAgent(loaded.table, np.random.default_rng(seed)), config,
                               learning=learning, learn_online=learn_online,
                               fallback=fallback)


def load_config_table(config: AgentConfig, table_path=None, *, check_spec: bool = True):
    """The Q-table ``table_path``, or the agent config's (``training.table_path``, a relative
    one read in the package folder), checked against the config's state spec unless
    ``check_spec`` is False.

    Raises:
        FileNotFoundError: No such file; for the config's relative path, the message says
            where it was read.
        QTableError: The table is corrupt or made for another state spec.
    """
    path = table_path or config.resolved_table_path()
    try:
        return load_qtable(path, expected_spec=config.spec() if check_spec else None)
    except FileNotFoundError as exc:
        if table_path or Path(config.table_path).is_absolute():
            raise
        package = Path(__file__).resolve().parent.parent
        raise FileNotFoundError(
            f"{exc} (the agent config's training.table_path {config.table_path!r} is "
            f'relative, so it is read in the package folder {package}; give an absolute '
            'path)') from None
