"""ROS 2 freeway agent node: ``ros2 run ftc_ros agent`` (or the ``agent`` console script).

    agent --ros-args --params-file config/agent_node.yaml -p learning:=true

A thin wrapper around a runner controller (by default the Q-learning agent of
:mod:`ftc_ros.agent.controller` with the shipped table): it answers every section state
with the section and corridor commands, stamped with the state's ``time_s``, and publishes
the section rewards; the coordinated agent also reads the signal plans and the intersection
state (n_p from each phase's green over the next cycle).  Parameters ``learning``
(online Q-updates, the table saved to ``save_path``) and ``explore`` (epsilon-greedy
choices, no updates).  Units as in the field names of
:mod:`ftc_contracts.ros.interfaces`.  See docs/INTERFACES.md.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from rclpy.node import Node

from ftc_contracts.control import ControlLayout
from ftc_contracts.files import hold_file
from ftc_contracts.readings import SectionReading
from ftc_contracts.ros import codec
from ftc_contracts.ros import interfaces as itf
from ftc_contracts.ros.cycles import ByCycle
from ftc_contracts.ros.node import (SubscriberGate, declare, decoded, default_sim_time,
                                    publishers, run_node, subscribe, usage)

from ..agent.config import AgentConfig, load_agent_config
from ..agent.controller import section_reward
from ..agent.qtable_io import QTableError, save_qtable
from ..registry import CONTROLLERS, load_coordinated, with_configs

#: Where a learning agent keeps its table by default (ROS's per-user folder).
DEFAULT_SAVE_PATH = Path('~/.ros/ftc_ros/qtable_online.npz')
QL_CONTROLLERS = ('ql_coordinated',)

PARAMETERS = (
    ('controller', 'ql_coordinated', "Freeway controller: 'ql_coordinated' (the paper's "
                                     "agent, can learn), or any other name run_scenario "
                                     "knows (e.g. feedback, alinea, ql_uncoordinated)."),
    ('table_path', '', 'Q-table to load; empty: the table of agent.yaml (the shipped one).'),
    ('agent_config', '', 'agent.yaml to read (the agents\', and the C_b, eps0, v_f, w and '
                     'rho_j of the feedback laws); empty: the shipped one.'),
    ('feedback_config', '', 'feedback.yaml to read (feedback, alinea, and the law the '
                        'agents fall back on); empty: the shipped one.'),
    ('learning', False, 'Explore and update the table online (Q-learning controllers).'),
    ('explore', False, 'Explore (epsilon-greedy) without updating the table (learn from '
                       'the recorded bag afterwards).'),
    ('save_path', '', 'Where a learning agent saves (and resumes) its table; empty: '
                      '~/.ros/ftc_ros/qtable_online.npz.'),
    ('save_every_cycles', 20, 'Save the learning table every this many control cycles.'),
    ('exploration_seed', 0, 'Seed of the exploration generator.'),
    ('wait_for_subscribers', 0, 'Answer no state until both command topics have this many '
                                'matched subscribers (or wait_timeout_s has passed).'),
    ('wait_timeout_s', 60.0, 'Wall seconds wait_for_subscribers waits at most.'),
    ('sync_signal_plan', True, 'Act only once the signal plan and the intersection state '
                               'of the same cycle have arrived (coordinated agent).'),
)


@dataclass(frozen=True)
class AgentNodeConfig:
    controller: str
    table_path: str
    agent_config: str
    feedback_config: str
    learning: bool
    explore: bool
    save_path: str
    save_every_cycles: int
    exploration_seed: int
    wait_for_subscribers: int
    wait_timeout_s: float
    sync_signal_plan: bool

    def __post_init__(self):
        if self.save_every_cycles < 1:
            raise ValueError(f"parameter 'save_every_cycles' must be >= 1, got "
                             f'{self.save_every_cycles}')
        if self.exploration_seed < 0:
            raise ValueError(f"parameter 'exploration_seed' must be >= 0, got "
                             f'{self.exploration_seed}')

    def resolved_save_path(self) -> Path:
        return Path(self.save_path or DEFAULT_SAVE_PATH).expanduser()


def hold_save_path(c: AgentNodeConfig):
    """Hold the learning table's save path for this node: a lock file beside it (the open
    file; the lock goes when it is closed, or the process ends).

    Raises:
        ConfigError: Another learning agent on this machine holds the path: two would
            save over each other and resume from each other's table.
    """
    return hold_file(c.resolved_save_path(), "parameter 'save_path'", 'another learning agent')


def build_controller(c: AgentNodeConfig):
    """The controller the parameters name (ValueError for an unknown one)."""
    if c.controller in QL_CONTROLLERS:
        path = Path(c.table_path) if c.table_path else None
        if c.learning and c.resolved_save_path().exists():
            path = c.resolved_save_path()  # resume from the last saved table
        controller = load_coordinated(c.agent_config or None, c.feedback_config or None,
                                      table_path=path, learning=c.learning or c.explore,
                                      learn_online=c.learning, seed=c.exploration_seed)
        return controller, path or controller.config.resolved_table_path()
    if c.learning or c.explore:
        raise ValueError(f'controller {c.controller!r} does not learn; set learning and '
                         'explore false')
    if c.controller not in CONTROLLERS:
        raise ValueError(f"parameter 'controller': unknown controller {c.controller!r}; "
                         f"known: {', '.join(CONTROLLERS)}")
    controllers = with_configs(c.agent_config or None, c.feedback_config or None)
    return controllers[c.controller](), None


def reward_rows(readings: list[SectionReading], config: AgentConfig) -> list[dict]:
    """Rows of :data:`interfaces.SECTION_REWARD`: the agent's reward R of each section."""
    rows = []
    for r in readings:
        value = section_reward(r, config)
        rows.append(dict(section=r.index, time_s=r.time_s,
                         reward=0.0 if value is None else value,
                         defined=float(value is not None)))
    return rows


class AgentNode(Node):
    """The agent node (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('ftc_agent', **kwargs)
        self.config = AgentNodeConfig(**declare(self, PARAMETERS))
        default_sim_time(self)          # on the simulator's /clock, as its params file has it
        self._save_lock = hold_save_path(self.config) if self.config.learning else None
        try:
            self.controller, loaded = build_controller(self.config)
        except BaseException:
            if self._save_lock is not None:
                self._save_lock.close()
            raise
        self.needs_plan = bool(getattr(getattr(self.controller, 'spec', None),
                                       'include_arterial', False))
        self.sections: list | None = None
        self.scenario: codec.ScenarioInfo | None = None
        self.answered_s = -1.0
        self.cycles = 0
        #: what came for each cycle: the section state, the latest signal plan and the
        #: latest intersection readings (n_p from their greens ahead)
        self._states, self._plans, self._inters = ByCycle(), ByCycle(), ByCycle()
        self._last_msgs = None
        self._upstream_kmh: float | None = None
        self._pubs = publishers(self, (itf.SECTION_COMMANDS, itf.CORRIDOR_COMMANDS))
        # the reward of every state, for the recorder and offline learning (no one need listen)
        self._reward_config = load_agent_config(self.config.agent_config or None)
        self._reward_pub = publishers(self, (itf.SECTION_REWARD,))[itf.SECTION_REWARD.name]
        self._unsent_rewards: list[list[dict]] = []   # held until the listeners match
        self._gate = SubscriberGate(self, self._pubs.values(),
                                    self.config.wait_for_subscribers,
                                    self.config.wait_timeout_s)
        subscribe(self, [(itf.LAYOUT, self._on_layout), (itf.SCENARIO, self._on_scenario),
                         (itf.SECTION_STATE, self._on_state), (itf.SIGNAL_PLAN, self._on_plan),
                         (itf.INTERSECTION_STATE, self._on_intersections)])
        c = self.config
        if c.learning and c.table_path and loaded == c.resolved_save_path():
            self.get_logger().warning(
                f"resuming from the table saved at 'save_path' {loaded}; 'table_path' "
                f'{c.table_path} is not read (remove the saved table, or give another '
                "save_path, to start from it)")
        self.get_logger().info(f'controller {self.config.controller}'
                               + (f', table {loaded}' if loaded else '')
                               + (', learning' if self.config.learning else
                                  ', exploring' if self.config.explore else ''))

    # -- set-up -------------------------------------------------------------------------
    def _on_layout(self, msg) -> None:
        sections = decoded(self, itf.LAYOUT, msg, codec.sections_from_rows)
        if sections is not None:
            self.sections = sections
            self._configure()

    def _on_scenario(self, msg) -> None:
        scenario = decoded(self, itf.SCENARIO, msg, lambda rows: codec.scenario_from_row(rows[0]))
        if scenario is not None:
            self.scenario = scenario
            self._upstream_kmh = scenario.freeway_speed_kmh
            self._configure()

    @property
    def ready(self) -> bool:
        return self.sections is not None and self.scenario is not None

    def _configure(self) -> None:
        if not self.ready:
            return
        self.controller.reset(ControlLayout(tuple(self.sections), self.scenario.warmup_s,
                                            self.scenario.seed))
        self.answered_s = -1.0
        self.get_logger().info(f'{len(self.sections)} sections, warm-up '
                               f'{self.scenario.warmup_s:g} s')

    # -- acting -------------------------------------------------------------------------
    def _on_state(self, msg) -> None:
        readings, acts = decoded(self, itf.SECTION_STATE, msg, codec.readings_from_rows) \
            or ((), {})
        if not readings:
            return
        t = readings[0].time_s
        if t == self.answered_s and self._last_msgs is not None:
            self._send_rewards()
            self._publish(self._last_msgs)  # the simulator re-sent: answer again
            return
        if t < self.answered_s:
            return
        if t not in self._states:
            self._unsent_rewards.append(reward_rows(readings, self._reward_config))
        self._send_rewards()
        self._states.put(t, (readings, acts))
        self._try_act(t)

    def _send_rewards(self) -> None:
        """Publish the rewards held, once the listeners have matched (the gate of the
        commands): a reward published before the recorder matched was lost to the bag."""
        if not self._gate.is_open():
            return
        for rows in self._unsent_rewards:
            self._reward_pub.publish(itf.SECTION_REWARD.layout.to_msg(rows))
        self._unsent_rewards.clear()

    def _on_plan(self, msg) -> None:
        plan = decoded(self, itf.SIGNAL_PLAN, msg, codec.signal_states_from_rows)
        if plan is None:
            return
        t, _, states = plan
        if self.sections is not None:   # a plan without an intersection the agent needs
            missing = sorted({s.intersection for s in self.sections}
                             - {st.index for st in states})
            if missing:             # would fail its cycle: the plan held stays
                self.get_logger().error(f'ignored: {itf.SIGNAL_PLAN.name}: no plan for '
                                        f'intersection(s) {missing} beside the sections')
                return
        self._plans.put(t, states, latest_only=True)
        for k in self._states.times():
            self._try_act(k)

    def _on_intersections(self, msg) -> None:
        inters = decoded(self, itf.INTERSECTION_STATE, msg, codec.intersections_from_rows)
        if not inters:
            return
        t = inters[0].time_s
        self._inters.put(t, inters, latest_only=True)
        self._try_act(t)

    def _of_cycle(self, held: ByCycle, t: float):
        """What ``held`` (plans or intersection readings) has for cycle ``t``; None: a
        coordinated agent in step with the simulator waits for it (its arterial state),
        others take the latest held or none."""
        if t not in held and self.needs_plan and self.config.sync_signal_plan:
            return None
        return held.latest_at(t, ())

    def _try_act(self, t: float) -> None:
        if not self.ready or t not in self._states:
            return
        signals, inters = self._of_cycle(self._plans, t), self._of_cycle(self._inters, t)
        if signals is None or inters is None:
            return
        readings, acts = self._states.pop(t)
        self._states.drop_before(t)
        try:
            commands = self.controller.act(t, readings, inters, signals)
        except ValueError as exc:
            self.get_logger().error(f'no commands for t = {t:g} s: {exc}')
            return
        rows, corridor = codec.command_rows(t, commands, self.sections, acts,
                                            self.scenario.freeway_speed_kmh,
                                            self._upstream_kmh)
        self._upstream_kmh = corridor['upstream_speed_limit_kmh']
        self._last_msgs = (rows, corridor)
        self.answered_s = t
        self._publish(self._last_msgs)
        self.cycles += 1
        if self.config.learning and self.cycles % self.config.save_every_cycles == 0:
            self.save()

    def _publish(self, msgs) -> None:
        if not self._gate.is_open():
            return  # the simulator re-sends the state: answered then
        rows, corridor = msgs
        # corridor first: the simulator moves on once it holds both
        self._pubs[itf.CORRIDOR_COMMANDS.name].publish(
            itf.CORRIDOR_COMMANDS.layout.to_msg([corridor]))
        self._pubs[itf.SECTION_COMMANDS.name].publish(itf.SECTION_COMMANDS.layout.to_msg(rows))

    # -- saving -------------------------------------------------------------------------
    def save(self) -> Path | None:
        """Save the learning table atomically (None when not learning)."""
        if not self.config.learning:
            return None
        path = self.config.resolved_save_path()
        path.parent.mkdir(parents=True, exist_ok=True)
        save_qtable(path, self.controller.agent,
                    metadata=dict(source='ftc_agent online learning', cycles=self.cycles))
        self.get_logger().info(f'table saved to {path}')
        return path

    def destroy_node(self):
        if self.config.learning:
            self.save()
            self._save_lock.close()   # the lock goes with the file
        return super().destroy_node()


def main(args=None) -> int:
    return run_node(AgentNode, args, errors=(ValueError, FileNotFoundError, QTableError),
                    help_text=usage('agent', __doc__, PARAMETERS), prog='agent')


if __name__ == '__main__':
    import sys
    sys.exit(main())
