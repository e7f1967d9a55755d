"""Tabular Q-learning of the FTC agent: sparse Q-table, learning rate, exploration, agent.

Yuan and Ioannou, subsections "Reinforcement Learning" and "Other Variables and
Parameters".  Offers :func:`learning_rate` (eq. ``eq:Qlearningrate``),
:func:`exploration_probability` (eq. ``eq:epsgreedyprob``), the sparse :class:`QTable`
with its convergence rule, :class:`Transition` and :class:`QAgent` (greedy and
epsilon-greedy choice, updates).  States are the tuples of
:meth:`ftc_ros.agent.mdp.DiscretisationSpec.discretise`, actions indices into
:data:`ftc_ros.agent.mdp.ACTIONS`; the caller passes the available actions with every
state.  Pure module (numpy only).  Rewards and Q-values are dimensionless (R in [0, 1]).

See docs/AGENT.md ("Reward and learning").
"""
from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
import math
import numbers

import numpy as np

from ftc_ros.agent.mdp import N_ACTIONS, DiscretisationSpec

#: Default discount factor (see docs/AGENT.md).
DEFAULT_GAMMA = 0.8
#: Default convergence tolerance on |delta Q| (paper: 0.01).
DEFAULT_TOLERANCE = 0.01
#: Default number of consecutive small updates for a pair to count as converged.
DEFAULT_WINDOW = 3
#: Floor of the exploration probability (paper: 0.05).
MIN_EXPLORATION = 0.05
#: Exponent of the learning-rate law (paper: 0.8).
LEARNING_RATE_EXPONENT = 0.8


def _check_gamma(gamma: float) -> float:
    if isinstance(gamma, bool) or not isinstance(gamma, numbers.Real) \
            or not 0.0 <= gamma < 1.0:
        raise ValueError(f'gamma must be in [0, 1), got {gamma!r}')
    return float(gamma)


def _check_count(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise ValueError(f'{name} must be an integer >= 0, got {value!r}')
    return int(value)


def learning_rate(n_visits: int, gamma: float) -> float:
    """Learning rate ``eta = [1 / (1 + n (1 - gamma))]^0.8`` of a state-action pair.

    Args:
        n_visits: Updates already applied to the pair (before this one), >= 0.
        gamma: Discount factor in [0, 1).
    """
    n = _check_count('n_visits', n_visits)
    g = _check_gamma(gamma)
    return (1.0 / (1.0 + n * (1.0 - g))) ** LEARNING_RATE_EXPONENT


def exploration_probability(n_state_visits: int, n_available_actions: int) -> float:
    """Probability ``max{0.05, 1 / (1 + n(x) / (4 N_a(x)))}`` of a random action.

    Args:
        n_state_visits: Prior visits n(x) of the state (updates applied from it), >= 0.
        n_available_actions: Number of available actions N_a(x), >= 1.
    """
    n = _check_count('n_state_visits', n_state_visits)
    n_a = _check_count('n_available_actions', n_available_actions)
    if n_a < 1:
        raise ValueError('n_available_actions must be >= 1')
    return max(MIN_EXPLORATION, 1.0 / (1.0 + n / (4.0 * n_a)))


def _check_available(available: Sequence[int]) -> tuple[int, ...]:
    try:
        items = list(available)
    except TypeError:
        raise ValueError(f'available actions must be a sequence, got {available!r}') from None
    if not items:
        raise ValueError('available actions must not be empty')
    for a in items:
        if isinstance(a, bool) or not isinstance(a, numbers.Integral) \
                or not 0 <= a < N_ACTIONS:
            raise ValueError(f'available action {a!r} not an index in [0, {N_ACTIONS - 1}]')
    out = tuple(sorted(int(a) for a in items))
    if len(set(out)) != len(out):
        raise ValueError(f'available actions contain duplicates: {list(items)!r}')
    return out


def _check_action(action: int) -> int:
    if isinstance(action, bool) or not isinstance(action, numbers.Integral) \
            or not 0 <= action < N_ACTIONS:
        raise ValueError(f'action {action!r} not an index in [0, {N_ACTIONS - 1}]')
    return int(action)


@dataclass(frozen=True)
class Transition:
    """One learning sample, collected by any worker; plain data.

    Attributes:
        state: State tuple x.
        action: Index of the action taken in x.
        reward: Reward R of the cycle, in [0, 1].
        next_state: State tuple x' observed one cycle later.
        next_available: Indices of the actions available in x'.
    """

    state: tuple[int, ...]
    action: int
    reward: float
    next_state: tuple[int, ...]
    next_available: tuple[int, ...]

    def __post_init__(self):
        object.__setattr__(self, 'state', tuple(int(v) for v in self.state))
        object.__setattr__(self, 'next_state', tuple(int(v) for v in self.next_state))
        object.__setattr__(self, 'next_available', tuple(int(v) for v in self.next_available))
        object.__setattr__(self, 'action', int(self.action))
        object.__setattr__(self, 'reward', float(self.reward))


@dataclass(frozen=True)
class ConvergenceReport:
    """Convergence figures of a Q-table.

    Attributes:
        states_visited: Stored states (at least one update).
        pairs_visited: State-action pairs with at least one update.
        pairs_converged: Pairs whose last ``window`` updates all had |delta Q| < tolerance.
        share_converged: pairs_converged / pairs_visited (0 when nothing was visited).
        window: Number of consecutive small updates required.
        tolerance: Threshold on |delta Q|.
    """

    states_visited: int
    pairs_visited: int
    pairs_converged: int
    share_converged: float
    window: int
    tolerance: float

    def as_dict(self) -> dict:
        """Plain dict (for metadata and logs)."""
        return dict(states_visited=self.states_visited, pairs_visited=self.pairs_visited,
                    pairs_converged=self.pairs_converged,
                    share_converged=self.share_converged, window=self.window,
                    tolerance=self.tolerance)


class _Entry:
    """Per-state arrays over the N_ACTIONS actions."""

    __slots__ = ('q', 'visits', 'streak')

    def __init__(self):
        self.q = np.zeros(N_ACTIONS, dtype=np.float64)
        self.visits = np.zeros(N_ACTIONS, dtype=np.int64)
        self.streak = np.zeros(N_ACTIONS, dtype=np.int64)


class QTable:
    """Sparse Q-table: only states with at least one update are stored.

    Per stored state: Q-values (float64), update counts n(x, a) (int64) and the current
    streak of updates with |delta Q| < ``tolerance`` (int64), each over the
    ``N_ACTIONS`` joint actions.  Unstored pairs have Q = 0 and no visits.

    Args:
        spec: Discretisation that defines the state tuples.
        gamma: Discount factor in [0, 1) the values are learnt with.
        tolerance: Convergence threshold on |delta Q|, > 0.
    """

    def __init__(self, spec: DiscretisationSpec, gamma: float = DEFAULT_GAMMA,
                 tolerance: float = DEFAULT_TOLERANCE):
        if not isinstance(spec, DiscretisationSpec):
            raise TypeError(f'spec must be a DiscretisationSpec, got {type(spec).__name__}')
        if isinstance(tolerance, bool) or not isinstance(tolerance, numbers.Real) \
                or not math.isfinite(tolerance) or tolerance <= 0:
            raise ValueError(f'tolerance must be finite and > 0, got {tolerance!r}')
        self.spec = spec
        self.gamma = _check_gamma(gamma)
        self.tolerance = float(tolerance)
        self._entries: dict[tuple[int, ...], _Entry] = {}

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, state) -> bool:
        return tuple(state) in self._entries

    def states(self) -> Iterator[tuple[int, ...]]:
        """Stored states, in ascending tuple order."""
        return iter(sorted(self._entries))

    def q_values(self, state: Sequence[int]) -> np.ndarray:
        """Copy of the Q-values of ``state`` over all actions (zeros if unvisited)."""
        entry = self._entries.get(self.spec.check_state(state))
        return np.zeros(N_ACTIONS) if entry is None else entry.q.copy()

    def visits(self, state: Sequence[int]) -> np.ndarray:
        """Copy of the update counts n(x, a) of ``state`` over all actions."""
        entry = self._entries.get(self.spec.check_state(state))
        return np.zeros(N_ACTIONS, dtype=np.int64) if entry is None else entry.visits.copy()

    def state_visits(self, state: Sequence[int]) -> int:
        """n(x): updates applied from ``state`` over all actions."""
        entry = self._entries.get(self.spec.check_state(state))
        return 0 if entry is None else int(entry.visits.sum())

    def copy(self) -> QTable:
        """Independent deep copy (e.g. the frozen table handed to a worker)."""
        other = QTable(self.spec, self.gamma, self.tolerance)
        for key, entry in self._entries.items():
            new = _Entry()
            new.q[:] = entry.q
            new.visits[:] = entry.visits
            new.streak[:] = entry.streak
            other._entries[key] = new
        return other

    def _entry(self, key: tuple[int, ...]) -> _Entry:
        entry = self._entries.get(key)
        if entry is None:
            entry = self._entries[key] = _Entry()
        return entry

    def _lookup(self, key: tuple[int, ...]) -> _Entry | None:
        return self._entries.get(key)

    def convergence_report(self, window: int = DEFAULT_WINDOW) -> ConvergenceReport:
        """Counts and share of converged pairs (see docs/AGENT.md)."""
        window = _check_count('window', window)
        if window < 1:
            raise ValueError('window must be >= 1')
        visited = converged = 0
        for entry in self._entries.values():
            visited += int(np.count_nonzero(entry.visits))
            converged += int(np.count_nonzero(entry.streak >= window))
        share = converged / visited if visited else 0.0
        return ConvergenceReport(states_visited=len(self._entries), pairs_visited=visited,
                                 pairs_converged=converged, share_converged=share,
                                 window=window, tolerance=self.tolerance)

    def to_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(states int64 (S, L), q float64 (S, A), visits int64 (S, A), streak int64 (S, A)),
        rows in ascending state order."""
        keys = sorted(self._entries)
        length = self.spec.state_length
        states = np.array(keys, dtype=np.int64).reshape(len(keys), length)
        q = np.zeros((len(keys), N_ACTIONS), dtype=np.float64)
        visits = np.zeros((len(keys), N_ACTIONS), dtype=np.int64)
        streak = np.zeros((len(keys), N_ACTIONS), dtype=np.int64)
        for row, key in enumerate(keys):
            entry = self._entries[key]
            q[row], visits[row], streak[row] = entry.q, entry.visits, entry.streak
        return states, q, visits, streak

    @classmethod
    def from_arrays(cls, spec: DiscretisationSpec, gamma: float, tolerance: float,
                    states: np.ndarray, q: np.ndarray, visits: np.ndarray,
                    streak: np.ndarray) -> QTable:
        """Inverse of :meth:`to_arrays`, validating shapes, dtypes and values.

        Raises:
            ValueError: Inconsistent or out-of-range arrays.
        """
        table = cls(spec, gamma, tolerance)
        n_rows = states.shape[0] if states.ndim == 2 else -1
        if states.ndim != 2 or states.shape[1] != spec.state_length:
            raise ValueError(f'states has shape {states.shape}, expected (S, '
                             f'{spec.state_length})')
        for name, array in (('q', q), ('visits', visits), ('streak', streak)):
            if array.shape != (n_rows, N_ACTIONS):
                raise ValueError(f'{name} has shape {array.shape}, expected '
                                 f'({n_rows}, {N_ACTIONS})')
        for name, array in (('states', states), ('visits', visits), ('streak', streak)):
            if array.dtype.kind not in 'iu':
                raise ValueError(f'{name} has dtype {array.dtype}, expected integers')
        if q.dtype.kind != 'f':
            raise ValueError(f'q has dtype {q.dtype}, expected floats')
        if not np.all(np.isfinite(q)):
            raise ValueError('q holds non-finite values')
        if np.any(visits < 0) or np.any(streak < 0) or np.any(streak > visits):
            raise ValueError('visits/streak must satisfy 0 <= streak <= visits')
        if n_rows and np.any(visits.sum(axis=1) == 0):
            raise ValueError('a stored state has no visits')
        sizes = np.array([len(v) for v in spec.state_values()], dtype=np.int64)
        bad = np.argwhere((states < 0) | (states >= sizes))
        if bad.size:
            row, col = (int(v) for v in bad[0])
            spec.check_state(tuple(int(v) for v in states[row]))   # raises, naming the entry
            raise ValueError(f'state entry {col} of row {row} out of range')
        for row, raw_key in enumerate(states.tolist()):
            key = tuple(raw_key)
            if key in table._entries:
                raise ValueError(f'state {key} is stored twice')
            entry = table._entry(key)
            entry.q[:] = q[row]
            entry.visits[:] = visits[row]
            entry.streak[:] = streak[row]
        return table


class QAgent:
    """Adaptive epsilon-greedy Q-learning agent over a :class:`QTable`.

    Args:
        table: The Q-table to act on and learn into (kept by reference).
        rng: Seeded generator, e.g. ``numpy.random.default_rng(seed)``; the only source
            of randomness.

    ``act``/``greedy`` only read the table; ``update``/``apply_transitions`` write it.
    """

    def __init__(self, table: QTable, rng: np.random.Generator):
        if not isinstance(table, QTable):
            raise TypeError(f'table must be a QTable, got {type(table).__name__}')
        if not isinstance(rng, np.random.Generator):
            raise TypeError('rng must be a numpy.random.Generator')
        self.table = table
        self.rng = rng

    @property
    def gamma(self) -> float:
        """Discount factor of the table."""
        return self.table.gamma

    def greedy(self, state: Sequence[int], available: Sequence[int],
               min_visits: int = 0) -> int:
        """Available action with the largest Q(x, a); ties go to the lowest index.

        With ``min_visits`` > 0 only the actions tried at least that many times in
        ``state`` compete, and the first available action (hold) is taken when none was.
        The table starts at Q = 0 and the rewards are >= 0, so after a single visit the
        one action tried has the state's largest Q, whatever it earned, and plain greedy
        replays that exploratory action; ``min_visits`` keeps to the "known" state-action
        pairs of R-MAX (Brafman and Tennenholtz 2002).
        """
        key = self.table.spec.check_state(state)
        avail = _check_available(available)
        m = _check_count('min_visits', min_visits)
        entry = self.table._lookup(key)
        if entry is None:
            return avail[0]
        idx = np.asarray(avail, dtype=np.intp)
        if m > 0:
            idx = idx[entry.visits[idx] >= m]
            if idx.size == 0:
                return avail[0]
        return int(idx[int(np.argmax(entry.q[idx]))])

    def known(self, state: Sequence[int], available: Sequence[int],
              min_visits: int = 1) -> bool:
        """Whether an available action was tried at least ``max(1, min_visits)`` times in
        ``state``: the evidence :meth:`greedy` acts on with that ``min_visits``."""
        key = self.table.spec.check_state(state)
        avail = _check_available(available)
        m = max(1, _check_count('min_visits', min_visits))
        entry = self.table._lookup(key)
        if entry is None:
            return False
        return bool(np.any(entry.visits[np.asarray(avail, dtype=np.intp)] >= m))

    def exploration(self, state: Sequence[int], available: Sequence[int]) -> float:
        """Current exploration probability delta(x) for ``state`` with ``available``."""
        key = self.table.spec.check_state(state)
        return exploration_probability(self.table.state_visits(key),
                                       len(_check_available(available)))

    def act(self, state: Sequence[int], available: Sequence[int]) -> int:
        """Action index for ``state``: random with probability delta(x), else greedy."""
        key = self.table.spec.check_state(state)
        avail = _check_available(available)
        p_explore = exploration_probability(self.table.state_visits(key), len(avail))
        if self.rng.random() < p_explore:
            return avail[int(self.rng.integers(len(avail)))]
        return self.greedy(key, avail)

    def update(self, state: Sequence[int], action: int, reward: float,
               next_state: Sequence[int], next_available: Sequence[int]) -> float:
        """Apply one Q-learning update; return the signed change of Q(state, action).

        Args:
            state: State tuple x.
            action: Index of the action taken in x.
            reward: Reward of the cycle (finite; :func:`ftc_ros.agent.mdp.reward` gives [0, 1]).
            next_state: State tuple x' one cycle later.
            next_available: Indices of the actions available in x' (the max runs over
                these only).
        """
        return self._apply(*self._checked(state, action, reward, next_state, next_available))

    def _checked(self, state, action, reward, next_state, next_available):
        key = self.table.spec.check_state(state)
        next_key = self.table.spec.check_state(next_state)
        a = _check_action(action)
        next_avail = _check_available(next_available)
        if isinstance(reward, bool) or not isinstance(reward, numbers.Real) \
                or not math.isfinite(float(reward)):
            raise ValueError(f'reward must be a finite number, got {reward!r}')
        return key, a, float(reward), next_key, next_avail

    def _apply(self, key, a, reward, next_key, next_avail) -> float:
        next_entry = self.table._lookup(next_key)
        if next_entry is None:
            best_next = 0.0
        else:
            best_next = float(np.max(next_entry.q[np.asarray(next_avail, dtype=np.intp)]))
        entry = self.table._entry(key)
        eta = learning_rate(int(entry.visits[a]), self.table.gamma)
        target = reward + self.table.gamma * best_next
        delta = eta * (target - float(entry.q[a]))
        entry.q[a] += delta
        entry.visits[a] += 1
        if abs(delta) < self.table.tolerance:
            entry.streak[a] += 1
        else:
            entry.streak[a] = 0
        return delta

    def apply_transitions(self, transitions: Iterable[Transition]) -> list[float]:
        """Apply transitions in the given order; return their Q changes in that order.

        The order is the caller's: to merge episodes collected by parallel workers with a
        frozen copy of the table, sort them by a stable key (e.g. episode index) first so
        the learnt table does not depend on which worker finished first.  All transitions
        are validated before the first is applied, so a bad one leaves the table unchanged.
        """
        checked = []
        for tr in transitions:
            if not isinstance(tr, Transition):
                raise TypeError(f'expected a Transition, got {type(tr).__name__}')
            checked.append(self._checked(tr.state, tr.action, tr.reward, tr.next_state,
                                         tr.next_available))
        return [self._apply(*args) for args in checked]

    def convergence_report(self, window: int = DEFAULT_WINDOW) -> ConvergenceReport:
        """See :meth:`QTable.convergence_report`."""
        return self.table.convergence_report(window)
