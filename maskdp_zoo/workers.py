"""Independent tasks spread over worker processes, each on its own torch threads.

`run_tasks(fn, tasks, jobs)` runs `fn(task, cache)` for every task and yields what each call
yields, `(key, value)` pairs, as they are made. With `jobs=1` everything runs here, in order.
With more, each task runs whole in one of `jobs` spawned processes, and the pairs arrive in
the order they are made.

Tasks of one `group` are best run by one process, because they share what is costly to make
there: `cache` is a dict that lives as long as the process running the task, where a task
keeps what it made (a loaded model; the benchmark's envs also keep their compiled simulators
per process). A free process goes on with its group's next task; when its group is done it
takes the first group no process has started, and when every group has a process, it takes
the last tasks of the group with the most left. So a group costs one start-up in most
processes, and no process waits while another has a long queue. Which process runs which
task is therefore not fixed: a task must give the same pairs wherever it runs.

Workers are spawned, not forked: they start from the environment variables of this process
(its `MASKDP_ZOO_*` paths and thread settings), not from changes made to imported modules.
As with any spawning code, a script that calls this must guard its entry point with
``if __name__ == "__main__":``. `python benchmarks/parallel_benchmark.py` times the gain.
"""

from __future__ import annotations

import builtins
import os
import traceback
import warnings
from collections import deque
from collections.abc import Callable, Hashable, Iterable, Iterator


def check_jobs(jobs) -> int:
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be a whole number >= 1 (worker processes); got {jobs!r}")
    return jobs


class WorkerError(RuntimeError):
    """A worker process died, or raised an error other than a built-in one (named in the
    message). Errors cross the pipe as text (type, message, traceback), never as objects."""


def run_tasks(
    fn: Callable,
    tasks: Iterable,
    jobs: int = 1,
    threads: int | None = None,
    group: Callable[[object], Hashable] | None = None,
) -> Iterator[tuple]:
    """Yield the `(key, value)` pairs of `fn(task, cache)` over `tasks` (see the module's
    docstring). `fn` must be a module-level function, and the tasks and pairs plain data, to
    cross into the workers and back. `threads`: torch CPU threads of each worker (default
    `maskdp_zoo.threads.default_threads()`). `group(task)`: the group a task belongs to
    (default: each task its own). An error in a task stops the others and is raised here."""
    from maskdp_zoo.threads import check_threads, default_threads

    tasks = list(tasks)
    jobs = min(check_jobs(jobs), max(len(tasks), 1))
    threads = default_threads() if threads is None else check_threads(threads)
    if jobs == 1:
        cache: dict = {}
        for task in tasks:
            yield from fn(task, cache)
        return
    cpus = os.cpu_count() or 1
    if jobs * threads > cpus:
        warnings.warn(
            f"{jobs} worker processes of {threads} thread(s) on {cpus} CPUs share cores, and run slower than "
            f"{max(cpus // threads, 1)} would",
            stacklevel=2,
        )
    queues: dict = {}  # group -> deque of tasks, in the order given
    for i, task in enumerate(tasks):
        queues.setdefault(group(task) if group is not None else i, deque()).append(task)
    yield from _in_workers(fn, queues, jobs, threads)


class _Schedule:
    """Which task a free worker runs next (see the module's docstring)."""

    def __init__(self, queues: dict, jobs: int):
        self.queues, self.started = queues, set()
        self.current = [None] * jobs  # each worker's group
        self.seen = [set() for _ in range(jobs)]  # the groups each worker has run

    def next_task(self, worker: int, others_busy: bool = True):
        mine = self.current[worker]
        if mine is not None and self.queues[mine]:
            return self.queues[mine].popleft()
        fresh = [g for g, q in self.queues.items() if q and g not in self.started]
        if fresh:
            return self._take(worker, fresh[0], first=True)
        left = {g: len(q) for g, q in self.queues.items() if q}
        if not left:
            return None
        most = max(left, key=left.get)
        if left[most] < 2 and most not in self.seen[worker] and others_busy:
            return None  # one task left, and a start-up here: its own busy process will get to it
        return self._take(worker, most, first=False)

    def _take(self, worker: int, g, first: bool):
        self.started.add(g)
        self.seen[worker].add(g)
        self.current[worker] = g if first else None
        return self.queues[g].popleft() if first else self.queues[g].pop()

    def remaining(self) -> int:
        return sum(len(q) for q in self.queues.values())


def _in_workers(fn, queues: dict, jobs: int, threads: int):
    import multiprocessing
    from multiprocessing.connection import wait

    context = multiprocessing.get_context("spawn")
    schedule, conns, processes, busy = _Schedule(queues, jobs), [], [], set()
    try:
        for _ in range(jobs):
            here, there = context.Pipe()
            processes.append(context.Process(target=_worker, args=(there, fn, threads), daemon=True))
            processes[-1].start()
            there.close()
            conns.append(here)

        def give(w: int) -> None:
            task = schedule.next_task(w, others_busy=bool(busy - {w}))
            if task is not None:
                conns[w].send(task)
                busy.add(w)

        for w in range(jobs):
            give(w)
        while busy:
            for conn in wait([conns[w] for w in busy]):
                w = conns.index(conn)
                try:
                    kind, payload = conn.recv()
                except EOFError:
                    processes[w].join(timeout=5)
                    raise WorkerError(f"a worker process died (exit code {processes[w].exitcode})") from None
                if kind == "pair":
                    yield payload
                elif kind == "error":
                    raise _rebuilt(*payload)
                else:  # its task is done: it takes the next, and so may any worker left waiting
                    busy.discard(w)
                    for v in (w, *range(jobs)):
                        if v not in busy:
                            give(v)
    finally:
        for w, (conn, process) in enumerate(zip(conns, processes)):
            if w in busy:  # stopped mid-task (an error elsewhere, or the caller stopped reading)
                process.terminate()
            else:
                try:
                    conn.send(None)
                except OSError:
                    pass
        for conn, process in zip(conns, processes):
            process.join(timeout=10)
            if process.is_alive():
                process.terminate()
                process.join()
            conn.close()


def _worker(conn, fn, threads: int) -> None:
    """A worker's life: run the tasks it is sent, sending each pair home as it is made and
    ("done", None) after each task, until it is sent None."""
    import torch

    from maskdp_zoo.threads import set_default_threads

    torch.set_num_threads(threads)
    set_default_threads(threads)
    cache: dict = {}
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        try:
            for pair in fn(task, cache):
                conn.send(("pair", pair))
        except BaseException as error:  # sent home as text: its type's name, its message, its traceback
            conn.send(("error", (type(error).__module__, type(error).__qualname__, str(error), traceback.format_exc())))
            return
        conn.send(("done", None))


def _rebuilt(module: str, name: str, message: str, text: str) -> BaseException:
    """A worker's error, raised here: a built-in one (ValueError, FileNotFoundError, ...) as
    itself, any other as a WorkerError naming it; the worker's traceback as its cause."""
    kind = getattr(builtins, name, None) if module == "builtins" else None
    if isinstance(kind, type) and issubclass(kind, Exception):
        error = kind(message)
    else:
        error = WorkerError(f"{name}: {message}")
    error.__cause__ = WorkerError(f"in the worker process:\n{text}")
    return error
