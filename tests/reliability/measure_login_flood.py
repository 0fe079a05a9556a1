"""Login flood against a real server (docs/reliability.md, M8/H2): statuses and /healthz time.

Starts ``navhealth serve`` on a fresh SQLite database in a temp directory, sends 80 wrong
sign-ins from 40 threads while timing ``/healthz``, prints the status counts.
Run from the worktree root: ``PYTHONPATH=backend python tests/reliability/measure_login_flood.py``
"""

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

PORT = 8765
tmp = Path(tempfile.mkdtemp())
env = {
    **os.environ,
    "NAVHEALTH_DATABASE_URL": f"sqlite:///{tmp / 'nh.db'}",
    "NAVHEALTH_DATA_DIR": str(tmp / "data"),
    "NAVHEALTH_POOL_WORKERS": "1",
    "NAVHEALTH_WARMUP": "false",
    "NAVHEALTH_COOKIE_SECURE": "false",
}
nh = [sys.executable, "-m", "navhealth.cli"]
subprocess.run([*nh, "migrate"], env=env, check=True, capture_output=True)
subprocess.run([*nh, "admin", "create-org", "flood"], env=env, check=True, capture_output=True)
subprocess.run(
    [*nh, "admin", "create-user", "--org", "flood", "--username", "eng", "--role", "engineer"],
    env=env,
    input="correct horse 9\n",
    text=True,
    check=True,
    capture_output=True,
)
server = subprocess.Popen(
    [*nh, "serve", "--port", str(PORT)],
    env=env,
    stdout=subprocess.DEVNULL,
    stderr=subprocess.DEVNULL,
)
base = f"http://127.0.0.1:{PORT}"


def status(req: urllib.request.Request) -> int:
    try:
        with urllib.request.urlopen(req, timeout=120) as r:
            return r.status
    except urllib.error.HTTPError as e:
        return e.code


try:
    for _ in range(600):
        try:
            if status(urllib.request.Request(base + "/healthz")) == 200:
                break
        except OSError:
            pass
        time.sleep(0.1)
    health: list[float] = []
    done = threading.Event()

    def probe() -> None:
        while not done.is_set():
            t0 = time.monotonic()
            status(urllib.request.Request(base + "/healthz"))
            health.append(time.monotonic() - t0)
            time.sleep(0.05)

    def login(i: int) -> int:
        body = json.dumps({"username": "eng" if i % 2 else f"nobody{i}", "password": "wrong"})
        req = urllib.request.Request(
            base + "/api/v1/session", body.encode(), {"Content-Type": "application/json"}
        )
        return status(req)

    t = threading.Thread(target=probe)
    t.start()
    t0 = time.monotonic()
    with ThreadPoolExecutor(40) as pool:
        codes = Counter(pool.map(login, range(80)))
    wall = time.monotonic() - t0
    done.set()
    t.join()
    print(f"80 wrong sign-ins, 40 parallel: {dict(sorted(codes.items()))} in {wall:.1f} s")
    print(f"/healthz during the flood: {len(health)} probes, max {max(health):.2f} s")
finally:
    server.terminate()
    server.wait(30)
