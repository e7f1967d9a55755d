"""The Q-learning FTC agent as a runner controller: readings in, section commands out.

Yuan and Ioannou, subsection "Freeway Traffic Control Agent".  Implements the
:class:`sim_ros.runner.Controller` protocol; it sees only the plain readings the runner
hands it (no simulator import), so the same code runs in training workers, in evaluation
runs and behind a ROS node.

Per control cycle (``CONTROL_CYCLE_S`` = 30 s) and per freeway section i:

1. :func:`build_observation` turns the section's :class:`SectionReading` and the signal
   state of the intersection beside it (plan's dominant phase n_p, estimated approach
   demands) into a :class:`ftc_ros.agent.mdp.SectionObservation`, which the table's spec
   discretises into the state x.
2. The agent picks a joint action among :func:`ftc_ros.agent.mdp.available_actions` for the
   section's current limit: greedy when not learning, epsilon-greedy (``QAgent.act``) when
   learning.
3. :func:`action_command` turns it into a :class:`SectionCommand`: new limit
   ``apply_vsl(current, a)`` (never outside [60, 100] km/h, never more than 10 km/h from the
   previous one); ramp red time and LC advice only where the section has an on-ramp
   (None elsewhere, so the runner leaves those actuators alone).
4. ``incident_lc_advice`` is on whenever any section reports a closed lane, off otherwise
   (the paper: LC advice in the closed lane upstream of the incident is always on while it
   lasts; it is not a learnt action).

When learning, the reading of cycle t also gives the reward of the action chosen at t - 1
(:func:`section_reward`), and the controller records
``Transition(x_{t-1}, a_{t-1}, R_t, x_t, A(x_t))`` in :attr:`QLearningController.transitions`;
with ``learn_online`` it also applies it at once.

5. With ``upstream_vsl.enabled`` (``config/agent.yaml``) it also commands the most upstream
   sign: v0 by the paper's three-case equation and L0 by its lower bound at the incident
   time (:class:`ftc_ros.agent.upstream_vsl.UpstreamVsl`).  Off by default, see docs/AGENT.md.

Choices where the paper is silent:

* rho* = ``desired_density(d, C_b, v_f)`` with d = q_i + r_i, the section's measured
  mainline inflow plus on-ramp flow over the cycle, veh/h; C_b is the incident capacity
  while *this* section reports a closed lane, else the no-incident (merge) capacity
  (``config/agent.yaml``, measured in docs/CAPACITY.md).
* A cycle with d = 0 (empty freeway: rho* = 0 and the reward is undefined) gives no
  transition; neither does a decision taken before the scenario's warm-up ends.
* The mean travel time T_t is the mean of the reading's ``travel_times_s`` (None when no
  vehicle crossed: the reward is then 0, see :func:`ftc_ros.agent.mdp.reward`).
* The current limit is the controller's own last command, starting from the reading's
  limit snapped to the VSL grid {60, ..., 100} km/h; a section reporting more than one
  closed lane is observed as n_c = 1 (the paper's state has n_c in {0, 1}).
* Without a signal state for the intersection beside a section (fixed signal plans), a
  coordinated agent cannot build its state and raises ``ValueError``.
"""
from __future__ import annotations

import math
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

from ftc_contracts.control import Commands, ControlLayout, SectionCommand
from ftc_contracts.readings import SectionReading
from ftc_contracts.signals import IntersectionSignalState
from ftc_ros.agent.config import AgentConfig
from ftc_ros.agent.mdp import (ACTIONS, SPEED_LIMIT_MAX_KMH, SPEED_LIMIT_MIN_KMH,
                               SPEED_LIMIT_STEP_KMH, SectionObservation, apply_vsl,
                               available_actions, desired_density, reward)
from ftc_ros.agent.qlearning import QAgent, Transition
from ftc_ros.agent.upstream_vsl import UpstreamVsl

from .config import load_agent_config
from .qtable_io import load_qtable


def build_observation(reading: SectionReading,
                      signal: Optional[IntersectionSignalState]) -> SectionObservation:
    """Observation of section i from its reading and intersection k's signal state.

    Args:
        reading: The section's detector reading over the last cycle.
        signal: Signal state of the intersection beside the section, or None (the arterial
            fields are then None: only usable by an uncoordinated spec).
    """
    if signal is None:
        arterial = dict(dominant_phase=None, demand_e_veh_h=None, demand_s_veh_h=None,
                        demand_w_veh_h=None, demand_n_veh_h=None)
    else:
        est = signal.estimated
        arterial = dict(dominant_phase=int(signal.plan.dominant_phase),
                        demand_e_veh_h=float(est['E']), demand_s_veh_h=float(est['S']),
                        demand_w_veh_h=float(est['W']), demand_n_veh_h=float(est['N']))
    return SectionObservation(density_veh_km=float(reading.density_veh_km),
                              net_flow_veh_h=float(reading.net_flow_veh_h),
                              onramp_queue_m=float(reading.onramp_queue_m),
                              closed_lanes=min(1, int(reading.closed_lanes)), **arterial)


def mean_travel_time_s(reading: SectionReading) -> Optional[float]:
    """Mean travel time T_t of the vehicles that crossed the section this cycle, s."""
    times = reading.travel_times_s
    return sum(times) / len(times) if times else None


def section_reward(reading: SectionReading, config: AgentConfig) -> Optional[float]:
    """Reward R in [0, 1] of the cycle the reading covers, or None when d = q_i + r_i = 0.

    rho* uses C_b for the incident while the section reports a closed lane, else the
    no-incident capacity; see the module docstring.
    """
    demand = float(reading.inflow_veh_h) + float(reading.onramp_flow_veh_h)
    if demand <= 0:
        return None
    rho_star = desired_density(demand, config.bottleneck_capacity_veh_h(reading.closed_lanes),
                               config.free_flow_speed_kmh)
    return reward(float(reading.density_veh_km), float(reading.onramp_queue_m),
                  mean_travel_time_s(reading), float(reading.length_m) / 1000.0,
                  config.free_flow_speed_kmh, rho_star, config.reference_queue_m)


def due_reward(previous, reading: SectionReading, warmup_s: float,
               config: AgentConfig) -> Optional[float]:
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


class QLearningController:
    """Runner controller driven by a :class:`QAgent` (one table shared by all sections).

    Args:
        agent: The agent; its table's spec defines the state, its injected generator is the
            only randomness (exploration).
        config: Agent parameters (v_f, w_r, C_b).
        learning: Explore (epsilon-greedy) and record transitions; False: greedy, no
            records.
        learn_online: Also apply each transition to the table as it is recorded (requires
            ``learning``).

    Attributes:
        transitions: Transitions recorded since the last :meth:`reset`, in recording order
            (cycle by cycle, sections in reading order).
        rewards: Their rewards, same order.
        name: 'ql_coordinated', or 'ql_uncoordinated' without the arterial variables.
    """

    def __init__(self, agent: QAgent, config: AgentConfig, *, learning: bool = False,
                 learn_online: bool = False):
        if learn_online and not learning:
            raise ValueError('learn_online requires learning=True')
        self.agent = agent
        self.config = config
        self.learning = learning
        self.learn_online = learn_online
        self.spec = agent.table.spec
        self.name = 'ql_coordinated' if self.spec.include_arterial else 'ql_uncoordinated'
        self.transitions: List[Transition] = []
        self.rewards: List[float] = []
        self._onramp: Dict[int, bool] = {}
        self._beside: Dict[int, int] = {}
        self._warmup_s = 0.0
        self._limits: Dict[int, float] = {}
        self._previous: Dict[int, Tuple[Tuple[int, ...], int, float]] = {}
        self._lanes: Dict[int, int] = {}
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
        self._limits = {}
        self._previous = {}
        self.transitions = []
        self.rewards = []

    def act(self, time_s: float, sections: Sequence[SectionReading], intersections=(),
            signals: Sequence[IntersectionSignalState] = ()) -> Commands:
        """Commands for the next cycle from the readings of the one that ended at ``time_s``.

        Raises:
            ValueError: A coordinated agent without the signal state of a section's
                intersection, or a section the layout does not know.
        """
        if time_s + 1e-9 < self._warmup_s:
            # The paper's control kicks in after the warm-up; until then nothing is commanded
            # and nothing is remembered, so the first transition starts after it.
            return Commands()
        by_index: Mapping[int, IntersectionSignalState] = {s.index: s for s in signals}
        commands = {}
        for reading in sections:
            i = reading.index
            if i not in self._onramp:
                raise ValueError(f'section {i} is not in the layout given to reset()')
            signal = by_index.get(self._beside.get(i, i))
            if signal is None and self.spec.include_arterial:
                raise ValueError(f'no signal state for intersection {self._beside.get(i, i)} '
                                 f'beside section {i}; the coordinated agent needs it')
            state = self.spec.discretise(build_observation(reading, signal))
            limit = self._limits.get(i)
            if limit is None:
                limit = snap_speed_limit_kmh(float(reading.speed_limit_kmh))
            available = available_actions(self._onramp[i], limit)
            if self.learning:
                self._record(i, reading, state, available)
                action = self.agent.act(state, available)
            else:
                action = self.agent.greedy(state, available)
            command = action_command(action, limit, self._onramp[i])
            self._limits[i] = command.speed_limit_kmh
            self._previous[i] = (state, action, float(time_s))
            commands[i] = command
        incident = any(r.closed_lanes > 0 for r in sections)
        if self.upstream is None:
            return Commands(sections=commands, incident_lc_advice=incident)
        v0, l0 = self.upstream.step(sections, [self._lanes[r.index] for r in sections])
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


def load_controller(table_path=None, config_path=None, *, coordinated: bool | None = None
                    ) -> QLearningController:
    """A greedy (deployment) controller from a saved Q-table.

    Args:
        table_path: The table file; default: the agent config's table (the shipped one).
        config_path: ``agent.yaml`` to read; default: the shipped config.
        coordinated: Override the config's state (arterial variables or not).

    Raises:
        QTableError: The table is missing, corrupt, or made for another state spec.
    """
    import dataclasses

    import numpy as np

    config = load_agent_config(config_path)
    if coordinated is not None:
        config = dataclasses.replace(config, coordinated=coordinated)
    path = table_path or config.resolved_table_path()
    loaded = load_qtable(path, expected_spec=config.spec())
    return QLearningController(QAgent(loaded.table, np.random.default_rng(0)), config)
