"""Section 2 of ``make soak``: uploaders and signed-in readers against a real server.

20 uploader threads send distinct ~2 MB v1 logs (one simulated 600 s flight at 50 Hz, its
manifest's flight id changed per upload, so every upload is new content and a new analysis
job) while 10 readers, each signed in with its own account, cycle the fleet page, an
aircraft page, a flight page and the trends API; the server's local analysis pool (1
process) runs the queued analyses alongside. Afterwards the server idles and its RSS is
read at the start and end of the idle period. The login flood is
``tests/reliability/measure_login_flood.py`` run as it is, its two result lines parsed.
"""

from __future__ import annotations

import json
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
import numpy as np
from tests.api.helpers import make_org, new_database
from tests.soak.corpus import _members, _write_v1, _zip, simulated
from tests.soak.server import Server, rss_kib

ROOT = Path(__file__).resolve().parents[2]
TAILS = [f"LOAD-{i:02d}" for i in range(1, 6)]
PASSWORD = "soak reader pass 9"


class Variants:
    """Distinct v1 logs from one simulated flight (manifest flight id per upload): ~2 MB at
    the default 50 Hz IMU."""

    def __init__(self, imu_hz: float = 50.0) -> None:
        self.members = _members(_write_v1(simulated(seed=11, imu_hz=imu_hz, tail=TAILS[0])))
        self.manifest = json.loads(self.members["manifest.json"])
        self.n = 0
        self.lock = threading.Lock()

    def next(self) -> tuple[str, bytes]:
        with self.lock:
            self.n += 1
            n = self.n
        doc = {**self.manifest, "tail": TAILS[n % len(TAILS)], "flight_id": f"LOAD-F{n:05d}"}
        return doc["flight_id"], _zip({**self.members, "manifest.json": json.dumps(doc).encode()})


def _job_states(url: str) -> dict[str, Any]:
    """Analysis jobs by status at the end, and the most frequent error of the failed ones."""
    from sqlalchemy import text

    from navhealth.db import make_engine

    engine = make_engine(url)
    try:
        with engine.connect() as c:
            states = dict(
                c.execute(text("SELECT status, COUNT(*) FROM jobs GROUP BY status")).all()
            )
            errors = c.execute(
                text(
                    "SELECT error, COUNT(*) AS n FROM jobs WHERE status = 'failed' "
                    "GROUP BY error ORDER BY n DESC"
                )
            ).all()
    finally:
        engine.dispose()
    return {"states": states, "errors": [(str(e)[:160], n) for e, n in errors[:3]]}


def _p(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def run_load(
    kind: str,
    workdir: Path,
    progress,
    *,
    uploaders: int = 20,
    readers: int = 10,
    duration_s: float = 150.0,
    idle_s: float = 60.0,
) -> dict[str, Any]:
    tmp = Path(tempfile.mkdtemp(prefix=f"soak-load-{kind}-", dir=workdir))
    url, drop = new_database(kind, tmp)
    users = {f"reader{i}": (PASSWORD, "viewer") for i in range(readers)}
    _, key = make_org(url, users=users)
    variants = Variants()
    server = Server(url, tmp / "data", tmp / "server.log", pool_workers=1)
    t_all = time.monotonic()
    try:
        start_s = server.start()
        auth = {"Authorization": f"Bearer {key}"}
        seeded: list[str] = []
        with httpx.Client(base_url=server.base, timeout=120) as c:
            for _ in TAILS:  # one flight per tail before the load: every page has content
                _, blob = variants.next()
                r = c.post("/api/v1/flights", files={"file": ("s.zip", blob)}, headers=auth)
                r.raise_for_status()
                seeded.append(r.json()["flight"])
        rss_before = rss_kib(server.pid)
        stop = threading.Event()
        lock = threading.Lock()
        up_status: Counter[str] = Counter()
        up_times: list[float] = []
        read_status: Counter[str] = Counter()
        read_times: list[float] = []
        read_by_page: dict[str, list[float]] = {}
        errors: list[str] = []

        def uploader() -> None:
            with httpx.Client(base_url=server.base, timeout=300) as c:
                while not stop.is_set():
                    _, blob = variants.next()
                    t = time.monotonic()
                    try:
                        r = c.post("/api/v1/flights", files={"file": ("u.zip", blob)}, headers=auth)
                        s = str(r.status_code)
                        if r.status_code >= 300:
                            with lock:
                                errors.append(f"upload {s}: {r.text[:120]}")
                    except httpx.HTTPError as exc:
                        s = f"transport {type(exc).__name__}"
                    with lock:
                        up_status[s] += 1
                        up_times.append(time.monotonic() - t)

        def reader(i: int) -> None:
            with httpx.Client(base_url=server.base, timeout=120) as c:
                r = c.post("/api/v1/session", json={"username": f"reader{i}", "password": PASSWORD})
                if r.status_code != 200:
                    with lock:
                        read_status[f"sign-in {r.status_code}"] += 1
                    return
                n = i
                while not stop.is_set():
                    tail = TAILS[n % len(TAILS)]
                    flight = seeded[n % len(seeded)]
                    for page, path in (
                        ("fleet page", "/"),
                        ("aircraft page", f"/aircraft/{tail}"),
                        ("flight page", f"/flights/{flight}"),
                        (
                            "trends API",
                            f"/api/v1/aircraft/{tail}/trends?sensor=accel_z&metric=F_S_max",
                        ),
                    ):
                        t = time.monotonic()
                        try:
                            s = str(c.get(path).status_code)
                        except httpx.HTTPError as exc:
                            s = f"transport {type(exc).__name__}"
                        dt = time.monotonic() - t
                        with lock:
                            read_status[s] += 1
                            read_times.append(dt)
                            read_by_page.setdefault(page, []).append(dt)
                    n += 1

        threads = [threading.Thread(target=uploader) for _ in range(uploaders)]
        threads += [threading.Thread(target=reader, args=(i,)) for i in range(readers)]
        t0 = time.monotonic()
        for t in threads:
            t.start()
        while time.monotonic() - t0 < duration_s:
            time.sleep(min(15.0, duration_s - (time.monotonic() - t0)))
            with lock:
                progress(
                    f"load {kind}: {time.monotonic() - t0:.0f}/{duration_s:.0f} s, uploads "
                    f"{dict(up_status)}, reads {sum(read_status.values())}"
                )
        stop.set()
        for t in threads:
            t.join(600)
        load_s = time.monotonic() - t0
        peak_load = rss_kib(server.pid, "VmHWM")
        with httpx.Client(base_url=server.base, timeout=60) as c:
            health = c.get("/healthz").json()
        time.sleep(5)  # the last responses' buffers released
        rss_idle0 = rss_kib(server.pid)
        samples = [rss_idle0]
        t_idle = time.monotonic()
        while time.monotonic() - t_idle < idle_s:
            time.sleep(10)
            samples.append(rss_kib(server.pid))
        with httpx.Client(base_url=server.base, timeout=60) as c:
            health_end = c.get("/healthz").json()
        rss_idle1 = samples[-1]
    finally:
        server.stop()
    tracebacks = server.tracebacks()
    jobs = _job_states(url)
    drop()
    five = sum(n for s, n in {**up_status, **read_status}.items() if s.startswith("5"))
    failed = sum(n for s, n in up_status.items() if not s.startswith("2"))
    return {
        "kind": kind,
        "uploaders": uploaders,
        "readers": readers,
        "duration_s": load_s,
        "idle_s": idle_s,
        "uploads": dict(sorted(up_status.items())),
        "upload_mb": len(variants.next()[1]) / 1e6,
        "upload_p50": _p(up_times, 50),
        "upload_p99": _p(up_times, 99),
        "failed_uploads": failed,
        "reads": dict(sorted(read_status.items())),
        "read_n": len(read_times),
        "read_p50": _p(read_times, 50),
        "read_p99": _p(read_times, 99),
        "read_max": max(read_times) if read_times else float("nan"),
        "read_p99_by_page": {k: _p(v, 99) for k, v in sorted(read_by_page.items())},
        "five_xx": five,
        "errors": errors[:5],
        "tracebacks": tracebacks,
        "rss_before_mib": rss_before / 1024,
        "rss_peak_load_mib": peak_load / 1024,
        "rss_idle_start_mib": rss_idle0 / 1024,
        "rss_idle_end_mib": rss_idle1 / 1024,
        "rss_idle_max_mib": max(samples) / 1024,
        "jobs_after_load": health.get("jobs"),
        "jobs_after_idle": health_end.get("jobs"),
        "job_states": jobs,
        "start_s": start_s,
        "seconds": time.monotonic() - t_all,
    }


def run_login_flood(progress) -> dict[str, Any]:
    """``measure_login_flood.py`` as it is (its own server on SQLite); its lines parsed."""
    t0 = time.monotonic()
    cmd = [sys.executable, str(ROOT / "tests" / "reliability" / "measure_login_flood.py")]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=ROOT)
    out = p.stdout
    m1 = re.search(r"parallel: (\{.*\}) in ([\d.]+) s", out)
    m2 = re.search(r"(\d+) probes, max ([\d.]+) s", out)
    if p.returncode or not (m1 and m2):
        return {"error": (out + p.stderr)[-600:], "seconds": time.monotonic() - t0}
    codes = {int(k): v for k, v in re.findall(r"(\d+): (\d+)", m1.group(1))}
    codes = {k: int(v) for k, v in codes.items()}
    return {
        "codes": codes,
        "wall_s": float(m1.group(2)),
        "probes": int(m2.group(1)),
        "healthz_max_s": float(m2.group(2)),
        "five_xx": sum(v for k, v in codes.items() if k >= 500),
        "seconds": time.monotonic() - t0,
    }
