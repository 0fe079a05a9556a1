"""The process pool under the local runner (issue 16 M5, M6, M9): a dead or timed-out process
costs only its own task, and no pool process outlives the process that owns the pool.

The tasks are this module's functions, so a pool process imports only the pool and this file.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from navhealth.procpool import ProcessPool, TaskTimedOut, WorkerDied


def sleep_then(seconds: float, value: object) -> object:
    time.sleep(seconds)
    return value


def fail() -> None:
    raise KeyError("poison")


def whoami() -> int:
    return os.getpid()


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie is dead
    except OSError:
        return False


def _wait(cond, timeout: float) -> bool:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            return False
        time.sleep(0.02)
    return True


@pytest.fixture
def pool():
    p = ProcessPool(2)
    yield p
    p.shutdown()


def test_a_killed_process_costs_only_its_own_task(pool):
    a, b = pool.submit(sleep_then, 2.0, "a"), pool.submit(sleep_then, 2.0, "b")
    assert _wait(lambda: pool.pid_of(a) and pool.pid_of(b), 30)
    pid_a, pid_b = pool.pid_of(a), pool.pid_of(b)
    os.kill(pid_a, signal.SIGKILL)
    with pytest.raises(WorkerDied) as died:
        a.result(30)
    assert died.value.pid == pid_a and died.value.exitcode == -signal.SIGKILL
    assert b.result(30) == "b"
    assert pid_b in pool.pids() and pid_a not in pool.pids()
    assert pool.submit(sleep_then, 0, "again").result(30) == "again"  # a new process took over


def test_a_task_over_its_timeout_is_killed_alone(pool):
    hung = pool.submit(sleep_then, 3600, None, timeout_s=0.5)
    sibling = pool.submit(sleep_then, 1.5, "ok")
    with pytest.raises(TaskTimedOut, match="timed out after 0.5 s"):
        hung.result(30)
    assert sibling.result(30) == "ok"
    with pytest.raises(KeyError, match="poison"):
        pool.submit(fail).result(30)


def test_a_process_past_its_memory_bound_is_recycled_without_costing_a_task():
    # 1 KiB: every process is past it after its first task, so each task gets a new process
    pool = ProcessPool(1, max_rss_kib=1)
    try:
        futures = [pool.submit(whoami) for _ in range(3)]  # queued behind a retiring process
        pids = [f.result(60) for f in futures]
        assert len(set(pids)) == 3, pids
        assert _wait(lambda: not any(_alive(p) for p in pids), 10)
    finally:
        pool.shutdown()


def test_shutdown_stops_every_process_and_fails_running_tasks(pool):
    running = pool.submit(sleep_then, 3600, None)
    queued = [pool.submit(sleep_then, 3600, None) for _ in range(3)]
    assert _wait(lambda: pool.pid_of(running), 30)
    pids = pool.pids()
    pool.shutdown()
    with pytest.raises(WorkerDied):
        running.result(5)
    assert sum(f.cancelled() for f in queued) >= 2  # one may have been running too
    assert not any(_alive(p) for p in pids)


_OWNER = textwrap.dedent(
    """
    import sys, time
    sys.path[:0] = {path!r}
    from navhealth.procpool import ProcessPool
    from tests.reliability.test_procpool import sleep_then
    pool = ProcessPool(2)
    futures = [pool.submit(sleep_then, 3600, None) for _ in range(2)]
    while len(pool.pids()) < 2 or not all(pool.pid_of(f) for f in futures):
        time.sleep(0.02)
    print(*pool.pids(), flush=True)
    time.sleep(3600)
    """
)


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_pool_processes_die_with_their_owner(sig):
    owner = subprocess.Popen(
        [sys.executable, "-c", _OWNER.format(path=sys.path)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        pids = [int(p) for p in owner.stdout.readline().split()]
        assert len(pids) == 2 and all(_alive(p) for p in pids)
        owner.send_signal(sig)
        owner.wait(10)
        assert _wait(lambda: not any(_alive(p) for p in pids), 5), "a pool process outlived it"
    finally:
        if owner.poll() is None:
            owner.kill()
            owner.wait()
        owner.stdout.close()
