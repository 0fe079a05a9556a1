"""Pool processes left alive after their owner is SIGKILL-ed or SIGTERM-ed (docs/reliability.md M9).

Each round starts an owner process with a pool of 2 busy processes (``concurrent.futures.
ProcessPoolExecutor`` with spawn, as the local runner used before, or
:class:`navhealth.procpool.ProcessPool`), signals the owner, and counts the pool processes
still alive 5 s later (then kills them). Run from the worktree root:
``PYTHONPATH=backend:. python tests/reliability/measure_pool_lifetime.py [rounds]``
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

OWNER = textwrap.dedent(
    """
    import sys, time
    sys.path[:0] = {path!r}
    from tests.reliability.test_procpool import sleep_then
    if {kind!r} == "executor":
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor
        pool = ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn"))
        futures = [pool.submit(sleep_then, 3600, None) for _ in range(2)]
        while len(pool._processes) < 2:
            time.sleep(0.02)
        time.sleep(1.0)  # both busy
        print(*pool._processes, flush=True)
    else:
        from navhealth.procpool import ProcessPool
        pool = ProcessPool(2)
        futures = [pool.submit(sleep_then, 3600, None) for _ in range(2)]
        while not all(pool.pid_of(f) for f in futures):
            time.sleep(0.02)
        print(*pool.pids(), flush=True)
    time.sleep(3600)
    """
)


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def round_(kind: str, sig: int) -> int:
    owner = subprocess.Popen(
        [sys.executable, "-c", OWNER.format(path=sys.path, kind=kind)],
        stdout=subprocess.PIPE,
        text=True,
    )
    pids = [int(p) for p in owner.stdout.readline().split()]
    owner.send_signal(sig)
    owner.wait(30)
    owner.stdout.close()
    time.sleep(5.0)
    left = [p for p in pids if alive(p)]
    for p in left:
        os.kill(p, signal.SIGKILL)
    return len(left)


def main() -> None:
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    for kind in ("executor", "procpool"):
        for sig in (signal.SIGKILL, signal.SIGTERM):
            left = [round_(kind, sig) for _ in range(rounds)]
            print(
                f"{kind:9s} {sig.name}: {sum(1 for n in left if n)}/{rounds} rounds left a pool "
                f"process alive ({sum(left)} of {2 * rounds} processes)"
            )


if __name__ == "__main__":
    main()
