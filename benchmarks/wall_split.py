"""How a pass on 2 workers spends its wall time, against 1 worker (bench_evaluation,
bench_training): three factors that multiply to the 2-worker wall time over an even split
of the 1-worker pass's work.

- contention: the 2-worker pass's time inside its tasks over the 1-worker pass's (two SUMO
  processes slowing each other on the machine, or the machine's speed moving between the
  passes);
- tail: the wall time that the 2-worker tasks' own times give when the workers take them in
  order, each the next as it frees (within each batch, for training), over an even split
  of those times: what uneven task lengths cost;
- overhead: the measured wall time over that schedule (process spawns, imports, the pool,
  the learner between batches).

The side-by-side benchmarks that take ``--rounds`` (bench_evaluation, bench_training,
bench_ros_lockstep, bench_backends, bench_seam, bench_subscription_cost,
bench_corridor_length) run their passes in the order :func:`round_order` gives, so that a
drift of the machine's speed falls on all: over an even number of rounds every kind of
pass sits at the same mean position, and a steady drift cancels in the summed times.
"""
from __future__ import annotations

import argparse
import heapq
import math
from typing import Iterator, Sequence, TypeVar

from ftc_eval.report import mean_ci

T = TypeVar('T')


def add_rounds_argument(p: argparse.ArgumentParser, what: str) -> None:
    """``--rounds N`` (>= 1, default 1): ``what`` per pass kind, the order alternating."""
    def rounds(text: str) -> int:
        n = int(text)
        if n < 1:
            raise argparse.ArgumentTypeError(f'must be >= 1, got {n}')
        return n
    p.add_argument('--rounds', type=rounds, default=1,
                   help=f'{what}, the order alternating (default 1)')


def round_order(passes: Sequence[T], r: int) -> tuple[T, ...]:
    """The passes of round ``r`` (from 1): in the given order in odd rounds, else reversed."""
    return tuple(passes) if r % 2 == 1 else tuple(reversed(passes))


def alternating(passes: Sequence[T], rounds: int) -> Iterator[tuple[int, T]]:
    """(round, pass) for ``rounds`` rounds (numbered from 1), the order of ``passes``
    reversed every other round: a, b; b, a; ... so that a drift of the machine's speed
    falls on every kind of pass."""
    for r in range(1, rounds + 1):
        for item in round_order(passes, r):
            yield r, item


def ratio_interval(numerators: Sequence[float], denominators: Sequence[float]) -> str:
    """The per-round ratios numerator / denominator (one pair per round) as
    "mean ± 95 % half-width (n rounds)": how far the machine's drift leaves the ratio open.
    With one round there is no interval, only the ratio."""
    if len(numerators) != len(denominators) or not numerators:
        raise ValueError(f'need one denominator per numerator, got {len(numerators)} and '
                         f'{len(denominators)}')
    mean, half, n = mean_ci([a / b for a, b in zip(numerators, denominators)])
    if not math.isfinite(half):
        return f'{mean:.3f}x (1 round, no interval)'
    return f'{mean:.3f}x ± {half:.3f} ({n} rounds, 95 % t interval of the per-round ratios)'


def list_schedule_s(times_s: Sequence[float], workers: int) -> float:
    """Wall time (s) of ``workers`` processes that take the tasks in the given order, each
    the next one as it frees (as the harness's pool does), with nothing lost between
    tasks."""
    free_at = [0.0] * max(1, workers)
    for t in times_s:
        heapq.heappush(free_at, heapq.heappop(free_at) + t)
    return max(free_at)


def split_line(wall_1_s: float, batches_1: Sequence[Sequence[float]], wall_2_s: float,
               batches_2: Sequence[Sequence[float]]) -> str:
    """The split of the 2-worker wall time, as one printed line.

    Args:
        wall_1_s, wall_2_s: The passes' wall times, s.
        batches_1, batches_2: Each pass's task times (s), in batches that run one after
            the other (one batch for an evaluation; a training batch waits for its longest
            episode).
    """
    work_1 = sum(sum(b) for b in batches_1)
    work_2 = sum(sum(b) for b in batches_2)
    schedule = sum(list_schedule_s(b, 2) for b in batches_2)
    contention = work_2 / work_1
    tail = schedule / (work_2 / 2)
    overhead = wall_2_s / schedule
    return (f'2-worker wall over half the 1-worker task time: {wall_2_s / (work_1 / 2):.3f}x = '
            f'contention {contention:.3f} x tail {tail:.3f} x overhead {overhead:.3f} '
            f'(the 2-worker tasks scheduled on 2 processes: {schedule:.1f} s); 1-worker wall '
            f'over its task time: {wall_1_s / work_1:.3f}x')
