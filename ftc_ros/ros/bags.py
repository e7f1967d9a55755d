"""Bag I/O at the boundary: rosbag2 bags -> plain per-cycle records -> Q-learning transitions.

:func:`read_bag` turns a bag of the interface topics (written by the recorder or by
``ros2 bag record``) into a :class:`BagRun`: the layout, the scenario and one
:class:`Cycle` per control cycle; :func:`fill_missing_plans` fills in plans the recorder
missed.  :func:`transitions_from_run` rebuilds, per section, the transitions that
:class:`ftc_ros.agent.controller.QLearningController` records online, counting the skipped
ones by reason; :func:`learn_from_bags` applies them to a table.  Units as in the field
names of :mod:`ftc_contracts.ros.interfaces`.  See docs/INTERFACES.md ("Bags").
"""
from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
import hashlib
from pathlib import Path

from ftc_contracts.files import hold_file
from ftc_contracts.ros import codec
from ftc_contracts.ros import interfaces as itf
from ftc_ros.agent.config import load_agent_config
from ftc_ros.agent.controller import build_observation, load_config_table, section_reward
from ftc_ros.agent.mdp import ObservationError, action_index, available_actions
from ftc_ros.agent.qlearning import QAgent, Transition
from ftc_ros.agent.qtable_io import save_qtable
from ftc_ros.training.coordinated import agent_block, changed_reward


class BagError(ValueError):
    """A bag that cannot be read: missing, truncated, corrupt or without the interface."""


@dataclass
class Cycle:
    """What a bag holds about the control cycle that ended at ``time_s`` (s)."""

    time_s: float
    sections: list = field(default_factory=list)          # SectionReading, section order
    actuators: dict[int, codec.Actuators] = field(default_factory=dict)
    intersections: list = field(default_factory=list)     # IntersectionReading
    signals: tuple | None = None                       # IntersectionSignalState
    planned_at_s: float | None = None
    rewards: dict[int, float | None] = field(default_factory=dict)


@dataclass
class BagRun:
    """One bag as plain records."""

    path: Path
    sections: list[codec.SectionInfo]
    scenario: codec.ScenarioInfo | None
    cycles: list[Cycle]
    metrics: dict[str, float] | None
    #: messages that did not decode, by topic
    bad_messages: Counter = field(default_factory=Counter)
    topics: dict[str, int] = field(default_factory=dict)
    #: cycles whose plan was not recorded and was filled in (:func:`fill_missing_plans`)
    filled_plans: int = 0
    #: the freeway's speed field, the FREEWAY_SPEEDS rows in bag order
    speed_rows: list = field(default_factory=list)
    #: topic -> (messages read, messages listed) where fewer could be read than the bag's
    #: metadata lists (a damaged bag); empty when every message was read
    unread: dict[str, tuple[int, int]] = field(default_factory=dict)

    def assumed(self) -> list[str]:
        """What the bag lacks and the tools assume in its place, one line each."""
        out = []
        if self.scenario is None:
            out.append(f'{self.path}: no {itf.SCENARIO.name}: the warm-up is taken as 0 and '
                       'the gaps between cycles are not checked')
        if any(s.intersection for s in self.sections) and \
                not any(c.intersections for c in self.cycles):
            out.append(f'{self.path}: no {itf.INTERSECTION_STATE.name}: n_p is the plans\' '
                       'dominant phase, and the arterial queues (w_a) are unknown')
        return out

    def damage(self) -> str:
        """'' for a whole bag, else one line on what could not be read."""
        if not self.unread:
            return ''
        return (f'{self.path}: damaged: fewer messages could be read than its metadata '
                'lists: ' + ', '.join(f'{t} {r} of {n}'
                                      for t, (r, n) in sorted(self.unread.items())))


def _open_messages(path: Path, counts: dict | None = None):
    """Yield (topic, message) in bag order, deserialised with the bag's own definitions.

    ``counts`` (if given) gets, per interface topic, [messages read, messages the bag's
    metadata lists]: a damaged chunk can end the reading early without an error."""
    from rosbags.highlevel import AnyReader
    try:
        with AnyReader([path]) as reader:
            conns = [c for c in reader.connections if itf.topic_of(c.topic) is not None]
            if counts is not None:
                for c in conns:
                    counts.setdefault(c.topic, [0, 0])[1] += c.msgcount
            for conn, _stamp, raw in reader.messages(connections=conns):
                if counts is not None:
                    counts[conn.topic][0] += 1
                yield conn.topic, reader.deserialize(raw, conn.msgtype)
    except BagError:
        raise
    except Exception as exc:  # rosbags raises many types for a damaged bag
        what = ' '.join(str(exc).split())   # one line (a YAML error spans several)
        mcap = Path(path).is_dir() and any(Path(path).glob('*.mcap'))
        raise BagError(f'{path}: cannot read the bag ({type(exc).__name__}: {what})'
                       + (f'; `recover_bag {path}` writes its complete records to a new bag'
                          if mcap else '')) from exc


def read_bag(path) -> BagRun:
    """The interface records of one bag.

    Raises:
        BagError: The bag is missing, unreadable, or has no section state.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    if path.is_dir() and not (path / 'metadata.yaml').exists() \
            and not any(path.glob('*.mcap')) and not any(path.glob('*.db3')):
        inside = sorted(str(p.parent) for p in path.glob('*/metadata.yaml'))
        raise BagError(f'{path}: not a bag (no metadata.yaml and no .mcap or .db3 file)'
                       + (f'; the bags in it: {", ".join(inside)}' if inside else ''))
    if path.is_dir() and not (path / 'metadata.yaml').exists():
        remedy = (f'`recover_bag {path}` writes what it holds to a new bag'
                  if any(path.glob('*.mcap')) else
                  'its messages are in its .db3 file, which recover_bag cannot read (it '
                  'recovers MCAP bags only)')
        raise BagError(f'{path}: no metadata.yaml: the recorder never closed this bag (it '
                       'was killed, or is still recording), and rosbag2 bags cannot be '
                       f'read without it; {remedy}')
    sections, scenario, metrics = None, None, None
    cycles: dict[float, Cycle] = {}
    bad: Counter = Counter()
    topics: Counter = Counter()
    speed_rows: list = []
    runs: dict = {}          # each distinct scenario message: a run of its own

    def cycle(t: float) -> Cycle:
        return cycles.setdefault(t, Cycle(t))

    counts: dict[str, list[int]] = {}
    for name, msg in _open_messages(path, counts):
        topic = itf.topic_of(name)
        topics[topic.name] += 1   # by interface name, whatever the namespace
        if topic.layout is None:
            continue
        try:
            rows = topic.layout.decode(msg, name)
            if topic is itf.LAYOUT:
                sections = codec.sections_from_rows(rows)
            elif topic is itf.SCENARIO:
                scenario = codec.scenario_from_row(rows[0])
                runs.setdefault(scenario, None)
            elif topic is itf.METRICS:
                metrics = codec.metrics_from_row(rows[0])
            elif topic is itf.SECTION_STATE and rows:
                readings, acts = codec.readings_from_rows(rows)
                c = cycle(readings[0].time_s)
                c.sections, c.actuators = readings, acts
            elif topic is itf.INTERSECTION_STATE and rows:
                inters = codec.intersections_from_rows(rows)
                cycle(inters[0].time_s).intersections = inters
            elif topic is itf.SIGNAL_PLAN:
                t, planned_at, states = codec.signal_states_from_rows(rows)
                c = cycle(t)
                c.signals, c.planned_at_s = states, planned_at
            elif topic is itf.FREEWAY_SPEEDS:
                speed_rows.extend(rows)
            elif topic is itf.SECTION_REWARD and rows:
                c = cycle(rows[0]['time_s'])
                c.rewards = {int(r['section']): (r['reward'] if r['defined'] else None)
                             for r in rows}
        except itf.InterfaceError:
            bad[name] += 1
    if len(runs) > 1:   # their cycles share time_s: one run's would overwrite another's
        raise BagError(f'{path}: holds {len(runs)} runs ({itf.SCENARIO.name}: seeds '
                       f'{", ".join(str(r.seed) for r in runs)}), whose cycles have the same '
                       'times; record one run per bag')
    if not any(c.sections for c in cycles.values()):
        raise BagError(f'{path}: no {itf.SECTION_STATE.name} messages (topics found: '
                       f'{dict(topics) or "none"})')
    if sections is None:
        raise BagError(f'{path}: no {itf.LAYOUT.name} message')
    want = [s.index for s in sections]
    for c in cycles.values():   # a state of other sections than the layout's is not this run's
        if c.sections and [r.index for r in c.sections] != want:
            bad[f'{itf.SECTION_STATE.name} (not the layout\'s sections {want})'] += 1
            c.sections, c.actuators = [], {}
    if not any(c.sections for c in cycles.values()):
        raise BagError(f'{path}: no {itf.SECTION_STATE.name} message of the layout\'s '
                       f'sections {want}')
    ordered = [cycles[t] for t in sorted(cycles)]
    filled = fill_missing_plans(ordered)
    unread = {name: (r, n) for name, (r, n) in counts.items() if r < n}
    return BagRun(path, sections, scenario, ordered, metrics, bad, dict(topics), filled,
                  speed_rows, unread)


def bag_digest(path) -> str:
    """The sha256 of a bag's files (a folder's, by name; or the one file): which recording it
    is, whatever its path (a new recording at a deleted bag's path is another).

    Raises:
        BagError: It cannot be read."""
    path = Path(path)
    files = sorted(p for p in path.iterdir() if p.is_file()) if path.is_dir() else [path]
    h = hashlib.sha256()
    try:
        for f in files:
            h.update(f.name.encode() + b'\0')
            with open(f, 'rb') as stream:
                for block in iter(lambda: stream.read(1 << 20), b''):
                    h.update(block)
    except OSError as exc:
        raise BagError(f'{path}: cannot be read ({exc})') from None
    return h.hexdigest()


def fill_missing_plans(cycles: Sequence[Cycle]) -> int:
    """Give each cycle without a recorded plan the plan that was in force; the count.

    The plan topic keeps only its latest message (TRANSIENT_LOCAL, depth 1), so a
    recorder that falls behind can miss one.  Plans change only at a replan, and each
    message says when its plan was made (``planned_at_s``): the plan in force after cycle
    t is the next recorded one if that was planned at or before t, else the last recorded
    one before t.  This is exact; a cycle with neither stays without a plan.
    """
    with_plan = [c for c in cycles if c.signals]
    filled = 0
    for c in cycles:
        if c.signals or not c.sections:
            continue
        nxt = next((p for p in with_plan if p.time_s > c.time_s), None)
        prev = next((p for p in reversed(with_plan) if p.time_s < c.time_s), None)
        src = nxt if nxt is not None and nxt.planned_at_s <= c.time_s + 1e-9 else prev
        if src is not None:
            c.signals, c.planned_at_s = src.signals, src.planned_at_s
            filled += 1
    return filled


def _signal_beside(c: Cycle, info: codec.SectionInfo):
    if not c.signals:
        return None
    return next((s for s in c.signals if s.index == info.intersection), None)


def _reading_beside(c: Cycle, info: codec.SectionInfo):
    return next((r for r in c.intersections if r.index == info.intersection), None)


def transitions_from_run(run: BagRun, spec, config) -> tuple[list, Counter]:
    """(transitions in cycle-then-section order, skipped counts by reason) of a bag run.

    Args:
        run: The bag's records.
        spec: The table's :class:`ftc_ros.agent.mdp.DiscretisationSpec`.
        config: The learner's :class:`ftc_ros.agent.config.AgentConfig` (reward).
    """
    warmup = run.scenario.warmup_s if run.scenario else 0.0
    period = run.scenario.control_period_s if run.scenario else None
    info = {s.index: s for s in run.sections}
    out, skipped = [], Counter()
    cycles = [c for c in run.cycles if c.sections]
    for a, b in zip(cycles, cycles[1:]):
        if period is not None and abs(b.time_s - a.time_s - period) > 1e-6:
            skipped['gap between recorded cycles'] += len(a.sections)
            continue
        by_b = {r.index: r for r in b.sections}
        for ra in a.sections:
            s = info.get(ra.index)
            rb = by_b.get(ra.index)
            if s is None or rb is None:
                skipped['section missing from the layout or the next cycle'] += 1
                continue
            if a.time_s + 1e-9 < warmup:
                skipped['decided before the warm-up ended'] += 1
                continue
            sig_a, sig_b = _signal_beside(a, s), _signal_beside(b, s)
            if spec.include_arterial and (sig_a is None or sig_b is None):
                skipped['no signal plan recorded for the cycle'] += 1
                continue
            r = section_reward(rb, config)
            if r is None:
                skipped['no demand (reward undefined)'] += 1
                continue
            act = b.actuators[ra.index]
            try:
                change = act.speed_limit_kmh - ra.speed_limit_kmh
                action = action_index(change, act.ramp_red_s, act.lc_advice)
                available = available_actions(s.has_onramp, ra.speed_limit_kmh)
                if action not in available:
                    raise ValueError('not available')
                x = spec.discretise(build_observation(ra, sig_a, _reading_beside(a, s)))
                x2 = spec.discretise(build_observation(rb, sig_b, _reading_beside(b, s)))
                next_avail = available_actions(s.has_onramp, rb.speed_limit_kmh)
            except (ValueError, ObservationError):
                skipped['settings outside the action set or state space'] += 1
                continue
            out.append(Transition(x, action, r, x2, next_avail))
    return out, skipped


def learn_from_bags(paths: Sequence, out_path, table_path=None, config_path=None) -> dict:
    """Apply the transitions of every readable bag to a Q-table; write the new table.

    A bag that cannot be read is reported and skipped; the others are still learnt. A bag
    given more than once is learnt once (the others reported).

    Returns:
        A report: per bag the transitions used and skipped by reason (or its error), the
        totals, and the table written.

    Raises:
        ConfigError: ``out_path`` is held by a run that writes it (``train_agent``, a
            learning agent node), which would save over this table or it over theirs.
    """
    with hold_file(Path(out_path), '--out', 'another run writing this table'):
        return _learn_from_bags(paths, out_path, table_path, config_path)


def _learn_from_bags(paths: Sequence, out_path, table_path, config_path) -> dict:
    import numpy as np

    config = load_agent_config(config_path)
    loaded = load_config_table(config, Path(table_path) if table_path else None)
    src = Path(table_path) if table_path else config.resolved_table_path()
    agent = QAgent(loaded.table, np.random.default_rng(0))
    report = dict(table_in=str(src), bags=[], used=0, skipped=0)
    seen = set()
    learnt = set(loaded.metadata.get('learned_bag_digests', []))
    for p in paths:
        entry = dict(bag=str(p))
        if Path(p).resolve() in seen:   # its transitions once, not twice
            entry['error'] = f'{p}: given more than once; learnt once'
            report['bags'].append(entry)
            continue
        seen.add(Path(p).resolve())
        try:
            digest = bag_digest(p)
            if digest in learnt:     # the same recording, under any name
                raise BagError(f'{p}: learnt into {src} before (its learned_bag_digests '
                               'lists this recording); not learnt twice')
            run = read_bag(p)
        except BagError as exc:
            entry['error'] = str(exc)
            report['bags'].append(entry)
            continue
        entry['digest'] = digest
        transitions, skipped = transitions_from_run(run, agent.table.spec, config)
        agent.apply_transitions(transitions)
        entry.update(used=len(transitions), skipped=dict(skipped),
                     bad_messages=dict(run.bad_messages), filled_plans=run.filled_plans)
        if run.unread:   # learnt from the cycles read, their gaps skipped; said
            entry['damaged'] = run.damage()
        if run.assumed():
            entry['assumed'] = run.assumed()
        report['used'] += len(transitions)
        report['skipped'] += sum(skipped.values())
        report['bags'].append(entry)
    if report['used'] == 0:
        report['table_out'] = None
        return report
    dst = Path(out_path)
    meta = dict(loaded.metadata)
    changed = changed_reward(meta.get('agent'), config)
    if changed:   # learnt under another reward than the table's: said, and kept
        report['reward_changed'] = changed
        meta['agent_history'] = list(meta.get('agent_history', [])) + [
            dict(meta['agent'], episodes=int(meta.get('episodes', 0)))]
    meta['agent'] = agent_block(config)       # the config these updates were made under
    learnt_now = [b for b in report['bags'] if 'error' not in b]
    meta['learned_from_bags'] = list(meta.get('learned_from_bags', [])) + \
        [str(Path(b['bag']).resolve()) for b in learnt_now]
    meta['learned_bag_digests'] = list(meta.get('learned_bag_digests', [])) + \
        [b['digest'] for b in learnt_now]
    dst.parent.mkdir(parents=True, exist_ok=True)
    save_qtable(dst, agent, metadata=meta)
    report['table_out'] = str(dst)
    return report
