"""The batch loop every trainer shares, and the options of a training call.

Episodes run in batches of ``batch_episodes`` on a table frozen at the start of the batch,
in worker processes ('spawn': one libsumo per process) or as Ray tasks
(:mod:`ftc_ros.backends`), and come back in episode order, so the learner applies them in
the same order on any worker count and either backend (docs/AGENT.md, docs/SCALE_OUT.md).
"""
from __future__ import annotations

from collections.abc import Callable
import contextlib
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from ftc_contracts.processes import spawn_pool

from ..backends import LOCAL, Backend, ray_tasks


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
            atomically, after every ``save_every`` batches and after the last; None saves
            nothing.
        progress: Show a tqdm bar.
        backend: Where the episodes run (``ftc_ros.backends``); None: local processes.
        save_every: Save after every this many batches (>= 1; 1: after each).  A killed
            run resumes from the last save, so it reruns at most ``save_every`` batches.
    """

    episodes: int
    seed: int
    workers: int = 1
    scenario: object = None
    book: object = None
    out: Path | None = None
    progress: bool = False
    backend: Backend | None = None
    save_every: int = 1

    def __post_init__(self):
        if self.episodes < 1 or self.workers < 1:
            raise ValueError(f'episodes and workers must be >= 1, got {self.episodes} and '
                             f'{self.workers}')
        if isinstance(self.save_every, bool) or not isinstance(self.save_every, int) \
                or self.save_every < 1:
            raise ValueError(f'save_every must be an integer >= 1, got {self.save_every!r}')

    def saves_after(self, batch_number: int, last_batch: bool) -> bool:
        """Whether the table is saved after batch ``batch_number`` (1-based) of this call."""
        return self.out is not None and (last_batch or batch_number % self.save_every == 0)


def episode_batches(batch_tasks: Callable[[int, int], list], first: int, last: int,
                    batch_episodes: int, runner: Callable, workers: int, *,
                    desc: str | None = None, postfix: Callable[[], dict] | None = None,
                    backend: Backend | None = None, shared: str | None = None):
    """Run episodes ``first`` .. ``last - 1`` in batches; yield (tasks, results) per batch.

    ``batch_tasks(start, stop)`` makes a batch's tasks (on a table frozen for the batch);
    they run in ``workers`` spawned processes (in this one for 1), or as Ray tasks with
    ``workers`` in flight, and the results come back in episode order, so the learner
    applies them in the same order on any worker count and backend.  ``backend`` None is
    local processes.  ``shared`` names the tasks' field that holds the batch's frozen
    table(s): on Ray it is put into the object store once per batch rather than sent with
    every task (:meth:`ftc_ros.backends.RayTasks.map`).
    With ``desc`` a tqdm bar counts the episodes (``postfix()`` after each batch).  The
    pool (or the Ray connection) and the bar are closed at the end, also on error.
    """
    backend = LOCAL if backend is None else backend
    with contextlib.ExitStack() as stack:
        bar = None
        if desc is not None:
            bar = stack.enter_context(tqdm(total=last - first, unit='episode', desc=desc))
        if backend.is_ray:
            remote = stack.enter_context(ray_tasks(backend, workers))

            def run_batch(tasks):
                return remote.map(runner, tasks, shared=shared)
        elif workers > 1:
            # a pool whose worker dies breaks (multiprocessing.Pool lost the episode and
            # waited for it without end: a killed worker, or Ctrl-C, hung the training)
            pool = stack.enter_context(spawn_pool(
                workers, lost='a training worker process died (killed, or a SUMO crash): '
                              'the batch is lost'))

            def run_batch(tasks):
                return list(pool.map(runner, tasks))
        else:
            def run_batch(tasks):
                return [runner(t) for t in tasks]
        for start in range(first, last, batch_episodes):
            tasks = batch_tasks(start, min(start + batch_episodes, last))
            yield tasks, sorted(run_batch(tasks), key=lambda r: r.episode)
            if bar is not None:
                bar.update(len(tasks))
                if postfix is not None:
                    bar.set_postfix(**postfix())


def budget_block(first: int, done: int, asked: int, batch_episodes: int) -> dict:
    """The ``budget`` entry of a table's metadata: the episodes this run was asked for and
    those it trained (fewer when it was interrupted), and the batch size."""
    return dict(episodes_asked=int(asked), episodes_this_run=int(done - first),
                batch_episodes=int(batch_episodes))


def book_files(book) -> dict:
    """The files a scenario book was read from, for a table's metadata: its scenarios file
    and its networks file (None: the shipped one); {} without a book."""
    if book is None:
        return {}
    return dict(scenarios_file=str(book.path),
                networks_file=None if book.networks_file is None else str(book.networks_file))
