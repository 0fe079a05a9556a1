"""Section 3 of ``make soak``: random SIGKILLs of the server during ingest.

One database and data directory per backend; each round starts ``navhealth serve`` (its
start-up sweep removes crash leftovers older than ``orphan_grace_s``), runs 4 uploader
threads of distinct ~0.8 MB v1 logs and SIGKILLs the server 1.5-5 s later, mid-upload. An
upload counts as confirmed when its 202/200 answer arrived. After the last round a final
server start sweeps; then: every confirmed flight has its row, its raw file and a job
(0 lost), SQLite's ``PRAGMA integrity_check``, and no orphan left (raw files no flight
names, temp files). The pool-process kills of M5 are ``measure_job_kills.py``, run as is.
"""

from __future__ import annotations

import random
import re
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import httpx
from sqlalchemy import text
from tests.api.helpers import make_org, new_database
from tests.soak.load import Variants
from tests.soak.server import Server

ROOT = Path(__file__).resolve().parents[2]


def run_kills(kind: str, rounds: int, workdir: Path, progress) -> dict[str, Any]:
    from navhealth.db import make_engine

    tmp = Path(tempfile.mkdtemp(prefix=f"soak-kills-{kind}-", dir=workdir))
    url, drop = new_database(kind, tmp)
    _, key = make_org(url)
    auth = {"Authorization": f"Bearer {key}"}
    variants = Variants(imu_hz=20.0)  # ~0.8 MB: several confirmed per round
    rng = random.Random(16)
    confirmed: set[str] = set()
    answers: Counter[str] = Counter()
    lock = threading.Lock()
    sent = killed_mid = 0
    starts: list[float] = []
    env = dict(pool_workers=1, orphan_grace_s=1.0)
    t0 = time.monotonic()
    for n in range(1, rounds + 1):
        server = Server(url, tmp / "data", tmp / "server.log", **env)
        starts.append(server.start())
        stop = threading.Event()
        inflight = [0]

        def uploader(
            server: Server = server, stop: threading.Event = stop, inflight: list[int] = inflight
        ) -> None:
            nonlocal sent
            with httpx.Client(base_url=server.base, timeout=60) as c:
                while not stop.is_set():
                    _, blob = variants.next()
                    with lock:
                        sent += 1
                        inflight[0] += 1
                    try:
                        r = c.post("/api/v1/flights", files={"file": ("k.zip", blob)}, headers=auth)
                        with lock:
                            answers[str(r.status_code)] += 1
                            if r.status_code in (200, 202):
                                confirmed.add(r.json()["flight"])
                    except httpx.HTTPError as exc:
                        with lock:  # ConnectError: sent after the kill; others: cut by it
                            answers[type(exc).__name__] += 1
                        return
                    finally:
                        with lock:
                            inflight[0] -= 1

        threads = [threading.Thread(target=uploader) for _ in range(4)]
        for t in threads:
            t.start()
        time.sleep(rng.uniform(1.5, 5.0))
        with lock:
            killed_mid += inflight[0]
        server.kill()
        stop.set()
        for t in threads:
            t.join(60)
        if n % 5 == 0 or n == rounds:
            progress(
                f"kills {kind}: {n}/{rounds} rounds, {len(confirmed)} confirmed, "
                f"{time.monotonic() - t0:.0f} s"
            )
    final = Server(url, tmp / "data", tmp / "server.log", **env)
    final.start()
    time.sleep(3)  # the start-up sweep runs in the sweeper thread
    with httpx.Client(base_url=final.base, timeout=60) as c:
        unreadable = [
            f for f in confirmed if c.get(f"/api/v1/flights/{f}", headers=auth).status_code != 200
        ]
    final.stop()
    tracebacks = final.tracebacks()
    engine = make_engine(url)
    with engine.connect() as c:
        rows = dict(c.execute(text("SELECT id, sha256 FROM flights")).all())
        with_job = {r[0] for r in c.execute(text("SELECT flight_id FROM jobs")).all()}
        integrity = (
            c.execute(text("PRAGMA integrity_check")).scalar_one() if kind == "sqlite" else "n/a"
        )
    engine.dispose()
    data = tmp / "data"
    raw = {p.name for p in (data / "raw").rglob("*") if p.is_file()}
    temps = [p for p in (data / "tmp").glob("*") if p.is_file()] if (data / "tmp").exists() else []
    drop()
    lost = [f for f in confirmed if f not in rows or rows[f] not in raw]
    return {
        "kind": kind,
        "rounds": rounds,
        "uploads_sent": sent,
        "killed_in_flight": killed_mid,
        "confirmed": len(confirmed),
        "answers": dict(sorted(answers.items())),
        "lost": len(lost),
        "unreadable": len(unreadable),
        "rows": len(rows),
        "rows_without_raw": sum(1 for s in rows.values() if s not in raw),
        "rows_without_job": sum(1 for f in rows if f not in with_job),
        "orphan_raw": len(raw - set(rows.values())),
        "orphan_temp": len(temps),
        "integrity": integrity,
        "tracebacks": tracebacks,
        "start_s_median": sorted(starts)[len(starts) // 2],
        "seconds": time.monotonic() - t0,
    }


def run_job_kills(jobs: int, p_kill: float) -> dict[str, Any]:
    """``measure_job_kills.py`` as it is; its result line parsed."""
    t0 = time.monotonic()
    cmd = [sys.executable, str(ROOT / "tests" / "reliability" / "measure_job_kills.py")]
    env = {**__import__("os").environ}
    env["PYTHONPATH"] = f"{env.get('PYTHONPATH', '')}:{ROOT}".lstrip(":")
    p = subprocess.run(
        [*cmd, str(jobs), str(p_kill)],
        capture_output=True,
        text=True,
        timeout=900,
        cwd=ROOT,
        env=env,
    )
    m = re.search(
        r"(\d+) pool processes killed under (\d+) jobs, in (\d+) s: (\{.*?\}); attempts beyond "
        r"1 \+ own kills: (-?\d+); jobs charged for another's crash: (\d+)",
        p.stdout,
    )
    if p.returncode or not m:
        return {"error": (p.stdout + p.stderr)[-600:], "seconds": time.monotonic() - t0}
    states = dict(re.findall(r"'(\w+)': (\d+)", m.group(4)))
    return {
        "jobs": jobs,
        "p_kill": p_kill,
        "killed": int(m.group(1)),
        "jobs_hit": int(m.group(2)),
        "states": {k: int(v) for k, v in states.items()},
        "collateral": int(m.group(6)),
        "line": p.stdout.strip().splitlines()[-1],
        "seconds": time.monotonic() - t0,
    }
