"""Pool processes killed under running jobs: is any job charged for another's crash?
(docs/reliability.md M5).

An app on a fresh SQLite database with a local pool of 2 runs ``N`` jobs of
:mod:`tests.reliability.pool_jobs` (``slow-*``: 2 s each, the service's own claim and
bookkeeping); each time a job starts in a process, a killer decides with probability ``P``
to SIGKILL that process 0.2-1.5 s later, and notes which job it hit. At the end no job may
have more attempts than 1 + the kills it suffered. Run from the worktree root:
``PYTHONPATH=backend:. python tests/reliability/measure_job_kills.py [jobs] [P]``
"""

from __future__ import annotations

import os
import random
import signal
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

from fastapi.testclient import TestClient
from tests.api.helpers import make_org, new_database, service_settings
from tests.reliability import pool_jobs
from tests.reliability.test_job_runner import job, send

from navhealth.db import make_engine, make_sessionmaker
from navhealth.local_runner import LocalRunner
from navhealth.main import create_app


def main() -> None:
    n_jobs = int(sys.argv[1]) if len(sys.argv) > 1 else 30
    p_kill = float(sys.argv[2]) if len(sys.argv) > 2 else 0.2
    tmp = Path(tempfile.mkdtemp())
    url, _ = new_database("sqlite", tmp)
    settings = service_settings(url, tmp / "data", pool_workers=2, warmup=False, max_attempts=3)
    _, key = make_org(url)
    engine = make_engine(url)
    runner = LocalRunner(settings, make_sessionmaker(engine), job_fn=pool_jobs.run)
    rng = random.Random(16)
    kills: Counter[str] = Counter()
    stop = threading.Event()
    t0 = time.monotonic()
    with TestClient(create_app(settings, runner=runner)) as client:
        ids = [send(client, key, f"slow-{i}") for i in range(n_jobs)]

        def kill(j: str, pid: int) -> None:
            if runner.pid_of(j) == pid:
                os.kill(pid, signal.SIGKILL)
                kills[j] += 1

        def killer() -> None:
            seen: set[tuple[str, int]] = set()
            while not stop.wait(0.05):
                for j in ids:
                    pid = runner.pid_of(j)
                    if pid and (j, pid) not in seen:
                        seen.add((j, pid))
                        if rng.random() < p_kill:
                            threading.Timer(rng.uniform(0.2, 1.5), kill, (j, pid)).start()

        threading.Thread(target=killer, daemon=True).start()
        while True:
            bodies = [job(client, key, j) for j in ids]
            if all(b["status"] in ("succeeded", "failed") for b in bodies):
                break
            time.sleep(0.5)
        stop.set()
        runner.close()
    engine.dispose()
    states = Counter(b["status"] for b in bodies)
    collateral = sum(b["attempts"] - 1 - kills[b["id"]] for b in bodies)
    print(
        f"{n_jobs} jobs, P(kill) {p_kill}, {sum(kills.values())} pool processes killed under "
        f"{len(kills)} jobs, in {time.monotonic() - t0:.0f} s: {dict(states)}; attempts beyond "
        f"1 + own kills: {collateral}; jobs charged for another's crash: "
        f"{sum(1 for b in bodies if b['attempts'] - 1 > kills[b['id']])}"
    )


if __name__ == "__main__":
    main()
