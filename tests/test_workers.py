"""Work spread over worker processes: every result comes back, errors surface, and the
benchmark's numbers do not depend on how many processes share it."""

import json
import os
from collections import deque

import pytest

from maskdp_zoo.cli import main
from maskdp_zoo.workers import WorkerError, _Schedule, check_jobs, run_tasks
from maskdp_zoo.zoo.benchmark import _domain, _tasks, plan, run_benchmark


def squares(task, cache):
    """A task for the workers: (name, count) -> (name, k, k * k, pid, threads, reused cache)."""
    import torch

    name, count = task
    reused = "seen" in cache
    cache["seen"] = True
    for k in range(count):
        yield name, k, k * k, os.getpid(), torch.get_num_threads(), reused


def dying(task, cache):
    os._exit(3)
    yield


class TaskRefused(Exception):
    pass


def failing(task, cache):
    if task == "bad":
        raise ValueError("task 'bad' was refused")
    if task == "odd":
        raise TaskRefused("task 'odd' was refused")
    yield task, 1


def test_one_job_runs_the_tasks_here_in_order_sharing_one_cache():
    pairs = list(run_tasks(squares, [("a", 2), ("b", 1)], jobs=1))
    assert [p[:3] for p in pairs] == [("a", 0, 0), ("a", 1, 1), ("b", 0, 0)]
    assert {p[3] for p in pairs} == {os.getpid()} and [p[5] for p in pairs] == [False, False, True]


@pytest.mark.parametrize("group", [None, lambda task: int(task[0][1:]) % 3])
def test_workers_return_every_pair_of_every_task_on_their_own_threads(group):
    tasks = [(f"t{i}", 3) for i in range(6)]
    pairs = list(run_tasks(squares, tasks, jobs=2, threads=1, group=group))
    assert sorted(p[:3] for p in pairs) == sorted((f"t{i}", k, k * k) for i in range(6) for k in range(3))
    for i in range(6):  # a task runs whole in one process, its pairs in the order made
        mine = [p for p in pairs if p[0] == f"t{i}"]
        assert [p[1] for p in mine] == [0, 1, 2] and len({p[3] for p in mine}) == 1
    assert os.getpid() not in {p[3] for p in pairs} and {p[4] for p in pairs} == {1}


def test_an_error_in_a_worker_task_is_raised_here():
    with pytest.raises(ValueError, match="task 'bad' was refused") as raised:
        list(run_tasks(failing, ["ok", "bad", "ok2"], jobs=2))
    assert "Traceback" in str(raised.value.__cause__)  # the worker's own traceback
    with pytest.raises(WorkerError, match="TaskRefused: task 'odd' was refused"):  # not a built-in: named
        list(run_tasks(failing, ["ok", "odd"], jobs=2))


def test_a_worker_that_dies_is_reported():
    with pytest.raises(WorkerError, match=r"a worker process died \(exit code 3\)"):
        list(run_tasks(dying, ["a", "b"], jobs=2))


@pytest.mark.parametrize("jobs", [0, -1, 1.5, True, "2"])
def test_a_bad_job_count_is_refused(jobs):
    with pytest.raises(ValueError, match="jobs must be a whole number >= 1"):
        check_jobs(jobs)
    with pytest.raises(ValueError, match="jobs must be a whole number >= 1"):
        list(run_tasks(squares, [("a", 1)], jobs=jobs))


def test_a_free_worker_keeps_to_its_group_then_starts_a_new_one_then_shares_the_longest():
    queues = {g: deque(f"{g}{k}" for k in range(n)) for g, n in (("a", 4), ("b", 1), ("c", 2))}
    s = _Schedule(queues, jobs=2)
    assert [s.next_task(0), s.next_task(1)] == ["a0", "b0"]  # each starts a group
    assert s.next_task(1) == "c0"  # b is done: the group nobody has started
    assert [s.next_task(0), s.next_task(1)] == ["a1", "c1"]
    assert s.next_task(1) == "a3"  # nothing new: the last task of the group with most left
    assert s.next_task(0) == "a2" and s.next_task(0) is None and s.remaining() == 0
    lone = _Schedule({"a": deque(["a0", "a1"]), "b": deque(["b0"])}, jobs=2)
    assert [lone.next_task(0), lone.next_task(0), lone.next_task(1)] == ["a0", "a1", "b0"]
    assert lone.next_task(0) is None  # nothing left
    one_left = _Schedule({"a": deque(["a0", "a1"])}, jobs=2)
    assert one_left.next_task(0) == "a0" and one_left.next_task(1) is None  # one task: not worth a start-up
    assert one_left.next_task(0) == "a1"
    idle = _Schedule({"a": deque(["a0", "a1"])}, jobs=2)
    assert idle.next_task(0) == "a0" and idle.next_task(1, others_busy=False) == "a1"  # no one else to run it


def test_benchmark_tasks_are_the_plan_with_the_random_draws_of_a_kind_together():
    available = {"maskdp-walker", "gpt-walker", "maskdp-cheetah"}
    planned, _ = plan(("walker", "cheetah"), ("goal", "prompt"), (20,), available)
    tasks = _tasks(planned)
    assert [i for t in tasks for i, _ in t] == list(range(len(planned)))  # each once, in plan order
    for t in tasks:
        assert len(t) == 1 or {job[2] for _, job in t} == {"random"}
        assert len({(job[0], job[1]) for _, job in t}) == 1  # one domain and kind
    assert sum(len(t) > 1 for t in tasks) == 2  # walker's and cheetah's random goal draws
    assert {_domain((t, {})) for t in tasks} == {"walker", "cheetah"}


def without_timings(x):
    if isinstance(x, dict):
        return {k: without_timings(v) for k, v in x.items() if k != "seconds"}
    return [without_timings(v) for v in x] if isinstance(x, list) else x


def test_the_benchmark_gives_the_same_numbers_on_two_processes():
    """The bundled walker zoo, a slice of each suite: the same results as one process, every
    score and entry, only the timings differ."""

    kwargs = dict(kinds=("goal", "prompt"), seeds=(0,), limit=2, num_envs=2, horizons=(20,), progress=False)
    one = run_benchmark(("walker",), log=lambda *_: None, **kwargs)
    two = run_benchmark(("walker",), log=lambda *_: None, jobs=2, **kwargs)
    assert len(one["results"]) == 3 * (5 + 3) and without_timings(two) == without_timings(one)


@pytest.mark.parametrize("model", ["maskdp-walker", "random"])
def test_eval_gives_the_same_numbers_on_two_processes(model, tmp_path):
    """The suite seeds of each kind shared between two workers, combined as one process
    combines them (the random policy's draws kept in order in one of them)."""

    def results(jobs):
        out = tmp_path / f"jobs{jobs}"
        argv = ["eval", "--model", model, "--task", "walker-walk", "--kind", "goal", "prompt", "--horizon", "20"]
        argv += ["--seeds", "0", "1", "--limit", "2", "--num-envs", "2", "--jobs", str(jobs), "--out", str(out)]
        assert main(argv) == 0
        (js,) = out.glob("*.json")
        return without_timings(json.loads(js.read_text()))

    one = results(1)
    assert [r["kind"] for r in one] == ["goal", "prompt"] and list(one[0]["per_seed"]) == ["0", "1"]
    assert results(2) == one


def test_an_eval_error_in_a_worker_is_the_same_one_line_error(capsys):
    argv = ["eval", "--model", "maskdp-walker", "--task", "walker-stand", "--seeds", "0", "1", "--start", "100000"]
    assert main([*argv, "--jobs", "2"]) == 2
    assert "start must index an entry of the suite" in capsys.readouterr().err
    assert main(["eval", "--model", "maskdp-nowhere", "--task", "walker-walk", "--jobs", "2"]) == 2
    assert "maskdp-nowhere" in capsys.readouterr().err  # refused here, before any worker starts


def test_more_workers_than_cpus_are_warned_about(monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    with pytest.warns(UserWarning, match="2 worker processes of 1 thread\\(s\\) on 1 CPUs share cores"):
        pairs = list(run_tasks(squares, [("a", 1), ("b", 1)], jobs=2))
    assert sorted(p[:3] for p in pairs) == [("a", 0, 0), ("b", 0, 0)]
