"""A process pool in which a dead or timed-out process costs only its own task.

``concurrent.futures.ProcessPoolExecutor`` breaks as a whole when one of its processes dies:
every task it holds fails with ``BrokenProcessPool``, so a killed analysis took its siblings
with it (issue 16 M5), and it cannot stop one task that hangs (M6). Here every process has its
own pipe and runs one task at a time; the parent knows which process runs which task, kills
only that one when its task outlives its timeout, and replaces it.

Pool processes die with the server (M9): on Linux each one asks the kernel for SIGKILL when
its parent exits (``prctl(PR_SET_PDEATHSIG)``), and checks that the parent did not already die
before it asked. The processes are spawned by the pool's own thread, which lives as long as the
pool (the death signal follows the thread that created the process).

A pool made with ``max_rss_kib`` recycles its processes: one whose resident memory is past the
bound after a task says so with the task's result and exits; the next task gets a new process.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import Any

log = logging.getLogger(__name__)

_PR_SET_PDEATHSIG = 1


class WorkerDied(BrokenProcessPool):
    """The process running the task died (killed, out of memory, crashed).

    A ``BrokenProcessPool`` so that callers written for the executor keep working.
    """

    def __init__(self, pid: int, exitcode: int | None) -> None:
        super().__init__(f"pool process {pid} died (exit code {exitcode})")
        self.pid, self.exitcode = pid, exitcode


class TaskTimedOut(WorkerDied):
    """The task outlived its timeout; its process was killed."""

    def __init__(self, pid: int, timeout_s: float) -> None:
        BrokenProcessPool.__init__(self, f"timed out after {timeout_s:g} s")
        self.pid, self.exitcode, self.timeout_s = pid, -signal.SIGKILL, timeout_s


def die_with_parent(parent_pid: int) -> None:
    """Ask the kernel to SIGKILL this process when its parent exits (Linux; else a no-op).

    Exits at once when the parent is already gone (it died before the request was made).
    """
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
                log.warning("prctl(PR_SET_PDEATHSIG) failed: errno %d", ctypes.get_errno())
        except (OSError, AttributeError):
            log.warning("prctl is unavailable; pool processes may outlive the server")
    if os.getppid() != parent_pid:
        os._exit(0)


def _rss_kib() -> int | None:
    """Resident memory of this process now [KiB] (Linux ``/proc``; None elsewhere)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return None


def _child_main(
    conn: Connection,
    parent_pid: int,
    initializer: Callable[..., None] | None,
    initargs: tuple,
    max_rss_kib: int | None = None,
) -> None:
    die_with_parent(parent_pid)
    # Ctrl-C in a terminal reaches the whole process group: the server shuts the pool down
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if initializer is not None:
        try:
            initializer(*initargs)
        except BaseException:
            log.exception("pool process initializer failed")
            os._exit(3)
    conn.send(("ready", os.getpid()))
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        task_id, fn, args = msg
        try:
            ok, value = True, fn(*args)
        except BaseException as exc:
            ok, value = False, exc
        del msg, fn, args  # what the task was given is garbage now, before the RSS is read
        rss = _rss_kib() if max_rss_kib else None
        # retiring is said with the result, so the parent hands this process no further task
        retire = rss is not None and max_rss_kib is not None and rss > max_rss_kib
        try:
            conn.send(("done", task_id, ok, value, retire))
        except Exception as exc:  # an unpicklable result or exception
            conn.send(("done", task_id, False, RuntimeError(f"{value!r} ({exc})"), retire))
        del value
        if retire:
            log.info("pool process %d retires: resident %d KiB > %d", os.getpid(), rss, max_rss_kib)
            return


@dataclass
class _Task:
    id: int
    fn: Callable[..., Any]
    args: tuple
    timeout_s: float | None
    future: Future = field(default_factory=Future)


@dataclass
class _Worker:
    proc: Any  # multiprocessing.Process
    conn: Connection
    ready: bool = False
    task: _Task | None = None
    deadline: float | None = None
    retiring: bool = False  # said so with its last result; exits, takes no further task


class ProcessPool:
    """``size`` processes, spawned on demand, each running one task at a time.

    Parameters
    ----------
    size
        Most processes at once.
    initializer, initargs
        Run once in every new process before its first task.
    max_rss_kib
        A process whose resident memory exceeds this after a task exits (recycled); None:
        never.
    """

    def __init__(
        self,
        size: int,
        *,
        initializer: Callable[..., None] | None = None,
        initargs: tuple = (),
        max_rss_kib: int | None = None,
    ) -> None:
        self.size = max(1, size)
        self._initializer, self._initargs = initializer, initargs
        self._max_rss_kib = max_rss_kib if max_rss_kib and max_rss_kib > 0 else None
        self._mp = multiprocessing.get_context("spawn")
        self._lock = threading.Lock()
        self._queue: deque[_Task] = deque()
        self._workers: list[_Worker] = []
        self._next_id = 0
        self._closed = False
        self._failed_spawns = 0
        self._spawn_after = 0.0
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_w, False)  # a full pipe already means "wake up"
        self._thread = threading.Thread(target=self._loop, name="navhealth-pool", daemon=True)
        self._thread.start()

    # --- public --------------------------------------------------------------------------------

    def submit(self, fn: Callable[..., Any], *args: Any, timeout_s: float | None = None) -> Future:
        """Run ``fn(*args)`` in a pool process; ``timeout_s`` bounds its run (None: unbounded).

        The future fails with :class:`WorkerDied` when the process dies, and with
        :class:`TaskTimedOut` when the task outlives ``timeout_s`` (its process is killed).
        """
        with self._lock:
            if self._closed:
                raise RuntimeError("the pool is shut down")
            self._next_id += 1
            bound = timeout_s if timeout_s and timeout_s > 0 else None
            task = _Task(self._next_id, fn, args, bound)
            self._queue.append(task)
        self._wake()
        return task.future

    def pids(self) -> list[int]:
        """Process ids of the live pool processes."""
        with self._lock:
            return [w.proc.pid for w in self._workers if w.proc.pid is not None]

    def pid_of(self, future: Future) -> int | None:
        """The process running ``future``'s task (None when queued or finished)."""
        with self._lock:
            for w in self._workers:
                if w.task is not None and w.task.future is future:
                    return w.proc.pid
        return None

    def shutdown(self, grace_s: float = 2.0) -> None:
        """Stop every process (SIGTERM, SIGKILL after ``grace_s``); queued tasks are cancelled.

        Running tasks' futures fail with :class:`WorkerDied`.
        """
        with self._lock:
            if self._closed:
                return
            self._closed = True
            queued, self._queue = list(self._queue), deque()
        self._wake()
        self._thread.join(timeout=10)
        with self._lock:
            workers, self._workers = self._workers, []
        for w in workers:
            with contextlib.suppress(Exception):
                w.proc.terminate()
        t_end = time.monotonic() + grace_s
        for w in workers:
            w.proc.join(timeout=max(0.0, t_end - time.monotonic()))
            if w.proc.is_alive():
                w.proc.kill()
                w.proc.join(timeout=5)
        for t in queued:
            t.future.cancel()
        _settle([(w.task, WorkerDied(w.proc.pid, w.proc.exitcode)) for w in workers if w.task])
        for w in workers:
            w.conn.close()
        os.close(self._wake_r)
        os.close(self._wake_w)

    # --- the pool's thread ---------------------------------------------------------------------

    def _wake(self) -> None:
        with contextlib.suppress(OSError):
            os.write(self._wake_w, b"x")

    def _spawn(self) -> None:
        parent, child = self._mp.Pipe(duplex=True)
        proc = self._mp.Process(
            target=_child_main,
            args=(child, os.getpid(), self._initializer, self._initargs, self._max_rss_kib),
            name="navhealth-pool-worker",
            daemon=True,
        )
        proc.start()
        child.close()
        self._workers.append(_Worker(proc, parent))

    def _assign(self) -> list[tuple[_Task, Any]]:
        """Hand queued tasks to idle ready processes and spawn processes for the rest."""
        settled: list[tuple[_Task, Any]] = []
        for w in self._workers:
            while w.ready and w.task is None and self._queue:
                task = self._queue.popleft()
                if task.future.cancelled():
                    continue
                try:
                    w.conn.send((task.id, task.fn, task.args))
                except (OSError, ValueError):  # the process is gone: not the task's fault
                    self._queue.appendleft(task)
                    w.ready = False
                    break
                except Exception as exc:  # an argument that does not pickle
                    settled.append((task, exc))
                    continue
                task.future.set_running_or_notify_cancel()  # False: cancelled; result dropped
                w.task = task
                w.deadline = None if task.timeout_s is None else time.monotonic() + task.timeout_s
        idle = sum(1 for w in self._workers if w.task is None)
        want = min(len(self._queue) - idle, self.size - len(self._workers))
        if want > 0 and time.monotonic() >= self._spawn_after:
            for _ in range(want):
                self._spawn()
        return settled

    def _loop(self) -> None:
        while True:
            try:
                if not self._turn():
                    return
            except Exception:  # the thread must live: its end SIGKILLs every pool process
                log.exception("process pool thread")
                time.sleep(0.5)

    def _turn(self) -> bool:
        with self._lock:
            if self._closed:
                return False
            settled = self._assign()
            objs: list[Any] = [self._wake_r]
            for w in self._workers:
                objs += [w.conn, w.proc.sentinel]
            wake_at = [w.deadline for w in self._workers if w.deadline is not None]
            if self._queue and self._spawn_after > time.monotonic():
                wake_at.append(self._spawn_after)
        _settle(settled)
        timeout = max(0.0, min(wake_at) - time.monotonic()) + 0.01 if wake_at else None
        ready = wait(objs, timeout)
        if self._wake_r in ready:
            with contextlib.suppress(OSError):
                os.read(self._wake_r, 4096)
        with self._lock:
            settled = self._collect(set(ready))
        _settle(settled)
        return True

    def _collect(self, ready: set[Any]) -> list[tuple[_Task, Any]]:
        """Results, deaths and timeouts of the processes; returns the futures to settle."""
        settled: list[tuple[_Task, Any]] = []
        now = time.monotonic()
        for w in list(self._workers):
            dead = False
            if w.conn in ready or w.proc.sentinel in ready:  # a retiring one sent, then exited
                try:
                    while w.conn.poll():
                        try:
                            msg = w.conn.recv()
                        except (EOFError, OSError):
                            raise
                        except Exception as exc:  # a result that does not unpickle here
                            task_id = w.task.id if w.task is not None else None
                            msg = ("done", task_id, False, RuntimeError(f"unreadable: {exc!r}"))
                        if msg[0] == "ready":
                            w.ready = True
                            self._failed_spawns = 0
                        elif w.task is not None and msg[1] == w.task.id:
                            _, _, ok, value, retire = msg
                            settled.append((w.task, _Outcome(ok, value)))
                            w.task, w.deadline = None, None
                            if retire:
                                w.retiring, w.ready = True, False
                except (EOFError, OSError):
                    dead = True
            if dead or w.proc.sentinel in ready or not w.proc.is_alive():
                w.proc.join(timeout=5)
                self._remove(w)
                if w.task is not None:
                    settled.append((w.task, WorkerDied(w.proc.pid, w.proc.exitcode)))
                elif w.retiring:
                    log.info("pool process %s recycled (resident memory bound)", w.proc.pid)
                elif not w.ready:  # its initializer failed: back off, no respawn storm
                    self._failed_spawns += 1
                    log.error("pool process %s exited before it was ready", w.proc.pid)
                    self._spawn_after = now + min(30.0, 0.5 * 2**self._failed_spawns)
                else:
                    log.warning("idle pool process %s died", w.proc.pid)
            elif w.task is not None and w.deadline is not None and now >= w.deadline:
                task = w.task
                log.warning("task %d of pool process %s timed out; killing it", task.id, w.proc.pid)
                w.proc.kill()
                w.proc.join(timeout=5)
                self._remove(w)
                settled.append((task, TaskTimedOut(w.proc.pid, task.timeout_s or 0.0)))
        return settled

    def _remove(self, w: _Worker) -> None:
        self._workers.remove(w)
        w.conn.close()


@dataclass
class _Outcome:
    ok: bool
    value: Any


def _settle(settled: list[tuple[_Task, Any]]) -> None:
    """Set the futures outside the lock: their callbacks may submit again."""
    for task, result in settled:
        if task.future.done():  # cancelled while it ran
            continue
        if isinstance(result, _Outcome):
            if result.ok:
                task.future.set_result(result.value)
            else:
                task.future.set_exception(result.value)
        else:
            task.future.set_exception(result)
