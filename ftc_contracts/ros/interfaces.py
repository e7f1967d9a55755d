"""The ROS 2 interface of ftc_ros, defined once: topic names, types, array layouts, units, QoS.

The simulator, agent and signal planner nodes, the bag recorder and the bag readers all
import it.  Offers the :class:`Topic` definitions (:data:`TOPICS`), their
``std_msgs/Float64MultiArray`` :class:`ArrayLayout` (encode, decode, checks that raise
:class:`InterfaceError` naming the topic, row and field), :func:`qos_profile` and
:data:`NODES` (what each node publishes and subscribes to), :func:`nodes_markdown_table`
and :func:`markdown_table` (``python -m ftc_contracts.ros.interfaces`` prints both tables).
No rclpy at import time: :meth:`ArrayLayout.to_msg` and :func:`qos_profile` import the ROS
types when called.  Units are in the field names; times in s of simulation time.
See docs/INTERFACES.md.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any

FLOAT64_MULTI_ARRAY = 'std_msgs/msg/Float64MultiArray'
CLOCK = 'rosgraph_msgs/msg/Clock'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'

#: QoS kinds of :class:`Topic`.
STATE, LATCHED, CLOCK_QOS = 'state', 'latched', 'clock'
STATE_DEPTH = 10


class InterfaceError(ValueError):
    """A message that does not match its topic's layout; names topic, row and field.

    ``row`` is the row's position in the message (from 0), or with ``row_label`` the
    index that the row carries in that field (``section 2``, ``intersection 3``)."""

    def __init__(self, topic: str, message: str, *, row: int | None = None,
                 field: str | None = None, row_label: str | None = None):
        where = topic
        if row is not None:
            where += f' {row_label or "row"} {row}'
        if field is not None:
            where += f' field {field!r}'
        super().__init__(f'{where}: {message}')
        self.topic, self.row, self.field = topic, row, field


FIELDS_PREFIX = 'fields:'


@dataclass(frozen=True)
class ArrayLayout:
    """Layout of a ``Float64MultiArray`` topic: a table (``row_label`` set) or one record."""

    fields: tuple[str, ...]
    row_label: str | None = None

    @property
    def fields_label(self) -> str:
        return FIELDS_PREFIX + ','.join(self.fields)

    def encode(self, rows: Sequence[Mapping[str, float]]) -> tuple[list[tuple[str, int, int]],
                                                                    list[float]]:
        """(dims as (label, size, stride), flat data) of ``rows`` (one row for a record)."""
        if self.row_label is None and len(rows) != 1:
            raise ValueError(f'a record layout takes exactly one row, got {len(rows)}')
        data = []
        for r, row in enumerate(rows):
            for f in self.fields:
                v = float(row[f])
                if not math.isfinite(v):
                    raise ValueError(f'row {r} field {f!r}: {v!r} is not finite')
                data.append(v)
        k = len(self.fields)
        if self.row_label is None:
            return [(self.fields_label, k, k)], data
        return [(self.row_label, len(rows), len(rows) * k), (self.fields_label, k, k)], data

    def to_msg(self, rows: Sequence[Mapping[str, float]]):
        """A ``std_msgs.msg.Float64MultiArray`` of ``rows``."""
        from std_msgs.msg import Float64MultiArray, MultiArrayDimension
        dims, data = self.encode(rows)
        msg = Float64MultiArray()
        msg.layout.dim = [MultiArrayDimension(label=label, size=size, stride=stride)
                          for label, size, stride in dims]
        msg.layout.data_offset = 0
        msg.data = data
        return msg

    def decode(self, msg: Any, topic: str = '') -> list[dict[str, float]]:
        """The rows of a message, each a field -> value dict.

        Raises:
            InterfaceError: Wrong dims, labels or length, or a non-finite value.
        """
        dims = list(msg.layout.dim)
        want = 1 if self.row_label is None else 2
        if len(dims) != want:
            raise InterfaceError(topic, f'expected {want} layout dim(s), got {len(dims)}')
        fdim = dims[-1]
        if fdim.label != self.fields_label:
            raise InterfaceError(topic, f'field dim label {fdim.label!r} is not '
                                        f'{self.fields_label!r}')
        k = len(self.fields)
        if int(fdim.size) != k:
            raise InterfaceError(topic, f'field dim size {fdim.size} is not {k}')
        n = 1
        if self.row_label is not None:
            if dims[0].label != self.row_label:
                raise InterfaceError(topic, f'row dim label {dims[0].label!r} is not '
                                            f'{self.row_label!r}')
            n = int(dims[0].size)
        offset = int(getattr(msg.layout, 'data_offset', 0))
        data = list(msg.data)[offset:]
        if len(data) != n * k:
            raise InterfaceError(topic, f'{len(data)} values for {n} row(s) x {k} fields')
        rows = []
        for r in range(n):
            row = {}
            for j, f in enumerate(self.fields):
                v = float(data[r * k + j])
                if not math.isfinite(v):
                    raise InterfaceError(topic, f'{v!r} is not finite', row=r, field=f)
                row[f] = v
            rows.append(row)
        return rows


@dataclass(frozen=True)
class Topic:
    """One topic of the interface: name, ROS type, QoS kind and (arrays) layout."""

    name: str
    msg_type: str
    qos: str
    layout: ArrayLayout | None = None
    description: str = ''


APPROACHES = ('E', 'S', 'W', 'N')

SECTION_STATE = Topic(
    'ftc/sections/state', FLOAT64_MULTI_ARRAY, STATE, ArrayLayout((
        'section', 'time_s', 'density_veh_km', 'inflow_veh_h', 'outflow_veh_h',
        'onramp_flow_veh_h', 'offramp_flow_veh_h', 'onramp_queue_m', 'closed_lanes',
        'mean_travel_time_s', 'travel_time_count', 'speed_limit_kmh', 'ramp_red_s',
        'lc_advice', 'length_m', 'offramp_queue_m', 'merge_occupancy_pct',
        'onramp_arrivals_veh_h'), 'section'),
    'Per-section detector readings over the control cycle that ended at time_s (the '
    'density counts every lane of the section\'s freeway edges, the auxiliary lanes of its '
    'ramps included: divided by lanes it is veh/km per mainline lane, nearly), '
    'and the actuator settings that were in force (simulator -> agent, planner, recorder).')
SECTION_REWARD = Topic(
    'ftc/sections/reward', FLOAT64_MULTI_ARRAY, STATE,
    ArrayLayout(('section', 'time_s', 'reward', 'defined'), 'section'),
    "Per-section reward R of the paper (in [0, 1] with its clip at 0, the default) for the "
    "cycle that ended at time_s; "
    'defined = 0 (reward 0) when the section had no demand (agent -> recorder).')
INTERSECTION_STATE = Topic(
    'ftc/intersections/state', FLOAT64_MULTI_ARRAY, STATE, ArrayLayout(
        ('intersection', 'time_s')
        + tuple(f'count_{d}_veh_h' for d in APPROACHES)
        + tuple(f'queue_{d}_m' for d in APPROACHES)
        + tuple(f'green_ahead_{j}_s' for j in range(1, 6)), 'intersection'),
    'Per-intersection approach counts (veh/h) and mean queue lengths (m) over the cycle, '
    'and the green (s) each phase 1..5 gets over the next cycle, -1 if unknown '
    '(simulator -> planner, agent, recorder).')
SIGNAL_PLAN = Topic(
    'ftc/signals/plan', FLOAT64_MULTI_ARRAY, LATCHED, ArrayLayout(
        ('intersection', 'time_s', 'planned_at_s', 'cycle_s')
        + tuple(f'green_{j}_s' for j in range(1, 6))
        + ('dominant_phase',) + tuple(f'flow_ratio_{j}' for j in range(1, 6))
        + ('flow_ratio_total',) + tuple(f'demand_{d}_veh_h' for d in APPROACHES),
        'intersection'),
    'The signal plan in force after the cycle that ended at time_s: cycle and 5 greens '
    '(s), dominant phase n_p, flow ratios, estimated approach demands (veh/h); a new plan '
    'has a new planned_at_s (planner -> simulator, agent).')
SECTION_COMMANDS = Topic(
    'ftc/commands/sections', FLOAT64_MULTI_ARRAY, STATE,
    ArrayLayout(('section', 'time_s', 'speed_limit_kmh', 'ramp_red_s', 'lc_advice'),
                'section'),
    'Commands for the next cycle, answering the state of time_s: speed limit (km/h), '
    'ramp-meter red time (s, 0 = meter off; 0 where there is no on-ramp), LC advice '
    '(agent -> simulator).')
CORRIDOR_COMMANDS = Topic(
    'ftc/commands/corridor', FLOAT64_MULTI_ARRAY, STATE,
    ArrayLayout(('time_s', 'upstream_speed_limit_kmh', 'upstream_zone_length_m',
                 'incident_lc_advice')),
    'Corridor-wide commands for the next cycle: the upstream zone limit v0 (km/h) over the '
    'last upstream_zone_length_m of the zone (L0, m; 0 = all of it), and the LC advice in '
    'the closed lane upstream of an incident (agent -> simulator).')
LAYOUT = Topic(
    'ftc/layout', FLOAT64_MULTI_ARRAY, LATCHED,
    ArrayLayout(('section', 'length_m', 'lanes', 'has_onramp', 'has_offramp',
                 'intersection'), 'section'),
    'The freeway sections of the simulated network and the intersection beside each '
    '(simulator -> all).')
SCENARIO = Topic(
    'ftc/scenario', FLOAT64_MULTI_ARRAY, LATCHED,
    ArrayLayout(('seed', 'duration_s', 'warmup_s', 'control_period_s', 'demand_factor',
                 'has_incident', 'incident_start_s', 'incident_end_s',
                 'freeway_speed_kmh')),
    'The running scenario (simulator -> all).')
METRICS = Topic(
    'ftc/metrics', FLOAT64_MULTI_ARRAY, LATCHED,
    ArrayLayout(('travel_time_min', 'stops', 'co2_g_veh_km', 'onramp_queue_m',
                 'arterial_queue_m', 'trips', 'failsafe_cycles', 'rejected_commands')),
    "The paper's metrics of the finished run (simulator -> recorder); -1 for a metric "
    'with no value (T_t, stops and E when no mainline trip was counted, trips 0; w_o and '
    'w_a with no cycle in the window).')
FREEWAY_SPEEDS = Topic(
    'ftc/freeway/speeds', FLOAT64_MULTI_ARRAY, STATE,
    ArrayLayout(('edge', 'bin_start_s', 'start_m', 'length_m', 'speed_kmh'), 'edge'),
    'Mean speed (km/h; -1 where the edge was empty) of every freeway mainline edge over '
    'one minute that has ended (from bin_start_s), edges numbered from the entry, start_m '
    'along the freeway: the time-space diagram (simulator -> recorder).')
CLOCK_TOPIC = Topic('/clock', CLOCK, CLOCK_QOS, None, 'Simulation time (simulator only).')
DIAGNOSTICS = Topic('/diagnostics', DIAGNOSTIC_ARRAY, STATE, None,
                    'Simulator health: WARN (with the error) for a cycle in which a command '
                    'or plan was refused or the fail-safe ran, OK once a cycle passes without '
                    'one; the counts since the start (fail-safe cycles, rejected commands and '
                    'plans, cycles without a plan) as values.')

#: Every topic of the interface, in documentation order; the recorder records them all.
TOPICS: tuple[Topic, ...] = (CLOCK_TOPIC, LAYOUT, SCENARIO, SECTION_STATE, SECTION_REWARD,
                             INTERSECTION_STATE, SIGNAL_PLAN, SECTION_COMMANDS,
                             CORRIDOR_COMMANDS, METRICS, FREEWAY_SPEEDS, DIAGNOSTICS)
BY_NAME: dict[str, Topic] = {t.name: t for t in TOPICS}


@dataclass(frozen=True)
class NodeTopics:
    """What one node publishes and subscribes to: its ``--help``, the node table of
    docs/INTERFACES.md, and a test that the running node makes exactly these."""

    node: str                      #: ROS node name
    executable: str                #: console script / ``ros2 run ftc_ros ...``
    module: str
    publishes: tuple[Topic, ...]
    subscribes: tuple[Topic, ...]


#: Every node of the package, by executable.
NODES: dict[str, NodeTopics] = {n.executable: n for n in (
    NodeTopics('ftc_sim', 'sim', 'sim_ros/sim_node.py',
               (CLOCK_TOPIC, LAYOUT, SCENARIO, SECTION_STATE, INTERSECTION_STATE, METRICS,
                FREEWAY_SPEEDS, DIAGNOSTICS),
               (SECTION_COMMANDS, CORRIDOR_COMMANDS, SIGNAL_PLAN)),
    NodeTopics('ftc_agent', 'agent', 'ftc_ros/ros/agent_node.py',
               (SECTION_COMMANDS, CORRIDOR_COMMANDS, SECTION_REWARD),
               (LAYOUT, SCENARIO, SECTION_STATE, SIGNAL_PLAN, INTERSECTION_STATE)),
    NodeTopics('ftc_signal_planner', 'signal_planner', 'arterial_ros/planner_node.py',
               (SIGNAL_PLAN,), (SECTION_STATE, INTERSECTION_STATE, SCENARIO)),
    NodeTopics('ftc_recorder', 'recorder', 'ftc_ros/ros/recorder_node.py', (), TOPICS),
)}


#: The topic whose subscribers a node's ``wait_for_subscribers`` counts (it holds its first
#: answers until they have all matched): the state, the commands, the plans.
WAITS_FOR = {'sim': SECTION_STATE, 'agent': SECTION_COMMANDS, 'signal_planner': SIGNAL_PLAN}


def listeners(node: str, running: Sequence[str]) -> int:
    """The ``wait_for_subscribers`` of node ``node`` (an executable) among the ``running``
    ones: how many of them subscribe to its :data:`WAITS_FOR` topic."""
    topic = WAITS_FOR[node]
    return sum(1 for n in running if n != node and topic in NODES[n].subscribes)


def topic_of(resolved: str) -> Topic | None:
    """The interface topic of a resolved name (as a bag or ``ros2 topic list`` shows it):
    ``/clock`` and ``/diagnostics`` as they are, the ``ftc/...`` topics under any namespace
    (``/ftc/layout``, ``/run_a/ftc/layout``); None for any other topic."""
    if resolved in BY_NAME:
        return BY_NAME[resolved]
    for t in TOPICS:
        if not t.name.startswith('/') and resolved.endswith('/' + t.name):
            return t
    return None


#: History depth of the recorder's subscriptions: it must not drop a message while it writes.
RECORDER_DEPTH = 1000


def qos_profile(topic: Topic, depth: int | None = None):
    """The ``rclpy.qos.QoSProfile`` of a topic (see docs/INTERFACES.md).

    ``depth`` overrides the history depth (a recorder keeps more than a consumer)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    if topic.qos == LATCHED:
        return QoSProfile(depth=depth or 1, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    if topic.qos == CLOCK_QOS:
        return QoSProfile(depth=depth or 1, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)
    return QoSProfile(depth=depth or STATE_DEPTH, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def message_class(topic: Topic):
    """The rclpy message class of a topic."""
    if topic.msg_type == FLOAT64_MULTI_ARRAY:
        from std_msgs.msg import Float64MultiArray
        return Float64MultiArray
    if topic.msg_type == CLOCK:
        from rosgraph_msgs.msg import Clock
        return Clock
    from diagnostic_msgs.msg import DiagnosticArray
    return DiagnosticArray


def rows_by_index(rows: Iterable[Mapping[str, float]], key: str, topic: str
                  ) -> dict[int, dict[str, float]]:
    """Rows keyed by their integer ``key`` field; duplicates and non-integers rejected."""
    out: dict[int, dict[str, float]] = {}
    for r, row in enumerate(rows):
        v = row[key]
        if v != int(v) or v < 0:
            raise InterfaceError(topic, f'{v!r} is not a valid index', row=r, field=key)
        if int(v) in out:
            raise InterfaceError(topic, f'duplicate {key} {int(v)}', row=r, field=key)
        out[int(v)] = dict(row)
    return out


def markdown_table() -> str:
    """The topic table of docs/INTERFACES.md (``python -m ftc_contracts.ros.interfaces``)."""
    qos = {STATE: f'reliable, volatile, depth {STATE_DEPTH}',
           LATCHED: 'reliable, TRANSIENT_LOCAL, depth 1', CLOCK_QOS: 'best effort, depth 1'}
    lines = ['| topic | type | QoS | layout | what |', '|---|---|---|---|---|']
    for t in TOPICS:
        if t.layout is None:
            shape = '-'
        elif t.layout.row_label is None:
            shape = f'1 record: `{t.layout.fields_label}`'
        else:
            shape = f'`{t.layout.row_label}` rows x `{t.layout.fields_label}`'
        lines.append(f'| `{t.name}` | `{t.msg_type}` | {qos[t.qos]} | {shape} | '
                     f'{t.description} |')
    return '\n'.join(lines)


def nodes_markdown_table() -> str:
    """The node table of docs/INTERFACES.md (``python -m ftc_contracts.ros.interfaces``)."""
    def names(topics: tuple[Topic, ...]) -> str:
        if topics == TOPICS:
            return 'every topic below, into a rosbag2 bag'
        return ', '.join(f'`{t.name}`' for t in topics) or '-'
    lines = ['| node (console script / `ros2 run ftc_ros ...`) | module | publishes | '
             'subscribes |', '|---|---|---|---|']
    for n in NODES.values():
        lines.append(f'| `{n.node}` (`{n.executable}`) | `{n.module}` | {names(n.publishes)} '
                     f'| {names(n.subscribes)} |')
    return '\n'.join(lines)


if __name__ == '__main__':
    print(nodes_markdown_table())
    print()
    print(markdown_table())
