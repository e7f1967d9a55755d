"""The batch loop every trainer shares, and the options of a training call.

Episodes run in batches of ``batch_episodes`` on a table frozen at the start of the batch,
in worker processes ('spawn': one libsumo per process), and come back in episode order, so
the learner applies them in the same order on any worker count (docs/AGENT.md).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import multiprocessing
from pathlib import Path

from tqdm import tqdm


@dataclass(frozen=True)
class TrainingOptions:
    """How one training call runs (the agent's parameters are its ``AgentConfig``).

    Attributes:
        episodes: Episodes to run in this call, >= 1.
        seed: Training seed; episode e runs with ``episode_seed(seed, e)``.
        workers: Worker processes; 1 runs the episodes in this process.
        scenario: Training scenario (a ``sim_ros.scenario.Scenario``); None reads the
            config's ``scenario`` from the book.
        book: Scenario book; None loads ``scenarios.yaml``.
        out: Where the table (or, uncoordinated, the folder of the three tables) is saved
            after every batch, atomically; None saves nothing.
        progress: Show a tqdm bar.
    """

    episodes: int
    seed: int
    workers: int = 1
    scenario: object = None
    book: object = None
    out: Path | None = None
    progress: bool = False

    def __post_init__(self):
        if self.episodes < 1 or self.workers < 1:
            raise ValueError(f'episodes and workers must be >= 1, got {self.episodes} and '
                             f'{self.workers}')


def episode_batches(batch_tasks: Callable[[int, int], list], first: int, last: int,
                    batch_episodes: int, runner: Callable, workers: int, *,
                    desc: str | None = None, postfix: Callable[[], dict] | None = None):
    """Run episodes ``first`` .. ``last - 1`` in batches; yield (tasks, results) per batch.

    ``batch_tasks(start, stop)`` makes a batch's tasks (on a table frozen for the batch);
    they run in ``workers`` spawned processes (in this one for 1), and the results come
    back in episode order, so the learner applies them in the same order on any worker
    count.  With ``desc`` a tqdm bar counts the episodes (``postfix()`` after each batch).
    The pool and the bar are closed at the end, also on error.
    """
    bar = None
    if desc is not None:
        bar = tqdm(total=last - first, unit='episode', desc=desc)
    pool = multiprocessing.get_context('spawn').Pool(workers) if workers > 1 else None
    try:
        for start in range(first, last, batch_episodes):
            tasks = batch_tasks(start, min(start + batch_episodes, last))
            results = pool.map(runner, tasks, chunksize=1) if pool else [runner(t)
                                                                         for t in tasks]
            yield tasks, sorted(results, key=lambda r: r.episode)
            if bar is not None:
                bar.update(len(tasks))
                if postfix is not None:
                    bar.set_postfix(**postfix())
    finally:
        if pool is not None:
            pool.close()
            pool.join()
        if bar is not None:
            bar.close()
