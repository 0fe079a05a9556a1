"""The dashboard's demo fleet and ``make run``: 6 tails x 15 flights through the real ingest path.

``python -m navhealth.dashboard.demo_fleet run`` migrates, creates the demo organisation and
one user per role, starts ``navhealth serve`` on http://127.0.0.1:8000, prints the sign-in,
and then uploads the demo flights **through the upload API** with the demo API key (the same
validation, storage, job and worker code as a ground station); the dashboard is usable at
once and the jobs page shows the analyses progressing. Seeding is resumable: a flight whose
``flight_id`` is already stored is skipped, so a second ``make run`` reuses the data.
``... demo_fleet seed`` does the seeding alone, analysing in this process.

The fleet (``RA-89001`` ... ``RA-89006``, flights of 20-40 min):

* 89001, 89005: healthy (89001 with mild ageing);
* 89002: sudden accelerometer failure: ``accel_x`` step of 40 sigma from flight 11 on;
* 89003: GNSS glitch episodes (60 m position spikes) on flights 5 and 10;
* 89004: gyro degrading slowly: bias sigma +6 % and tau +12 % a flight on all gyro axes;
* 89006: ``accel_y`` drifting (ramp growing over flights 6-8), then its IMU is replaced
  (new serial from flight 9 on): a new trend segment starts.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any

N_TAILS, N_FLIGHTS = 6, 15
REPLACED_TAIL, REPLACED_AT = 5, 8  # tail index, first flight index with the new IMU
ROLE_USERS = {
    "viewer": ("demo-viewer", "navhealth-viewer"),
    "engineer": ("demo-engineer", "navhealth-engineer"),
    "admin": ("demo-admin", "navhealth-admin"),
}


def demo_plan() -> Any:
    """The :class:`navhealth.simulation.FleetPlan` of the dashboard demo (module docstring)."""
    from navhealth.simulation.fleet import MILD_AGEING, NO_AGEING, Ageing, FleetPlan

    faults: dict[tuple[int, int], list[Any]] = {}
    for j in range(10, N_FLIGHTS):
        faults[(1, j)] = ["accel_x:step:300:40sigma"]
    faults[(2, 4)] = ["gnss_pos:spikes:400:60:10"]
    faults[(2, 9)] = ["gnss_pos:spikes:700:60:10", "gnss_pos:spikes:1100:60:10"]
    for k, j in enumerate(range(5, REPLACED_AT)):
        faults[(REPLACED_TAIL, j)] = [f"accel_y:ramp:300:{(k + 1) * 2e-6}"]
    ageing = {
        0: MILD_AGEING,
        1: MILD_AGEING,
        2: MILD_AGEING,
        3: Ageing(bias_sigma_growth=0.06, tau_drift=0.12, sensors=("gyro_x", "gyro_y", "gyro_z")),
        4: NO_AGEING,
        5: NO_AGEING,
    }
    return FleetPlan(
        n_tails=N_TAILS,
        n_flights=N_FLIGHTS,
        duration_s=(1200.0, 2400.0),  # 20-40 min flights (issue 6): seeding takes minutes
        seed=2026,
        ageing=ageing,
        faults=faults,
    )


def flight_name(plan: Any, i: int, j: int) -> str:
    return f"{plan.tail(i)}-{j + 1:04d}"


def simulate_zip(plan: Any, i: int, j: int, out: Path) -> Path:
    """Simulate flight ``j`` of tail ``i`` and write it as a format-v1 ZIP at ``out``."""
    from navhealth.flightlog import write_flightlog
    from navhealth.simulation import simulate_flight

    tail = plan.tail(i)
    t0 = datetime.fromisoformat(plan.start_utc.replace("Z", "+00:00")) + timedelta(days=j, hours=i)
    serial = f"IMU-SIM-{i + 1:04d}"
    if i == REPLACED_TAIL and j >= REPLACED_AT:
        serial += "-R1"
    log = simulate_flight(
        duration_s=plan.flight_duration(i, j),
        seed=plan.flight_seed(i, j),
        imu_hz=plan.imu_hz,
        gnss_hz=plan.gnss_hz,
        true_model=plan.true_model(i, j),
        faults=list(plan.faults.get((i, j), ())),
        tail=tail,
        flight_id=flight_name(plan, i, j),
        start_utc=t0.strftime("%Y-%m-%dT%H:%M:%SZ"),
        imu_serial=serial,
        gnss_serial=f"GNSS-SIM-{i + 1:04d}",
    )
    write_flightlog(out, log)
    return out


def order(plan: Any) -> list[tuple[int, int]]:
    """Upload order: flight by flight across the tails, so every tail's trend grows at once."""
    return [(i, j) for j in range(plan.n_flights) for i in range(plan.n_tails)]


def ensure_accounts(settings: Any) -> tuple[str, str]:
    """The demo organisation (``navhealth demo``'s), its API key, and one user per role."""
    from sqlalchemy import select

    from navhealth.accounts import service as accounts
    from navhealth.accounts.models import Org, User
    from navhealth.db import make_engine, make_sessionmaker
    from navhealth.demo import DEMO_ORG, seed_demo

    info = seed_demo(settings, flights=0, analyze=False)
    key = info.strip().splitlines()[-1].rsplit(" ", 1)[-1]
    engine = make_engine(settings.database_url)
    try:
        with make_sessionmaker(engine).begin() as s:
            org = s.scalar(select(Org).where(Org.name == DEMO_ORG))
            for role, (username, password) in ROLE_USERS.items():
                if s.scalar(select(User).where(User.username == username)) is None:
                    accounts.create_user(
                        s, org=org, username=username, password=password, role=role
                    )
            return org.id, key
    finally:
        engine.dispose()


def existing_flights(settings: Any, org_id: str) -> set[str]:
    from sqlalchemy import select

    from navhealth.all_models import import_models
    from navhealth.db import make_engine, make_sessionmaker
    from navhealth.flights.models import Flight

    import_models()
    engine = make_engine(settings.database_url)
    try:
        with make_sessionmaker(engine)() as s:
            return set(s.scalars(select(Flight.flight_id).where(Flight.org_id == org_id)))
    finally:
        engine.dispose()


def credentials_text(base: str) -> str:
    from navhealth.demo import DEMO_PASSWORD, DEMO_USER

    lines = [f"NavHealth dashboard on {base}/  (API docs at {base}/docs; Ctrl-C stops it)"]
    lines.append("demo sign-in (development only):")
    for role, (username, password) in ROLE_USERS.items():
        lines.append(f"  {role:9s} user: {username:14s} password: {password}")
    lines.append(f"  admin     user: {DEMO_USER:14s} password: {DEMO_PASSWORD}")
    return "\n".join(lines)


def upload_all(base: str, key: str, settings: Any, org_id: str, *, limit: int | None = None):
    """Upload the missing demo flights to the server at ``base`` (HTTP, the API key)."""
    import httpx

    plan = demo_plan()
    have = existing_flights(settings, org_id)
    todo = [(i, j) for i, j in order(plan) if flight_name(plan, i, j) not in have]
    todo = todo[:limit] if limit is not None else todo
    total = len(order(plan))
    done = total - len(todo)
    print(f"demo fleet: {done}/{total} flights stored, uploading {len(todo)}", flush=True)
    with tempfile.TemporaryDirectory() as tmp, httpx.Client(timeout=120) as client:
        for i, j in todo:
            name = flight_name(plan, i, j)
            path = simulate_zip(plan, i, j, Path(tmp) / f"{name}.zip")
            with path.open("rb") as f:
                r = client.post(
                    f"{base}/api/v1/flights",
                    files={"file": (path.name, f, "application/zip")},
                    headers={"Authorization": f"Bearer {key}"},
                )
            path.unlink()
            done += 1
            status = r.json().get("job", r.text[:200]) if r.status_code < 300 else r.text[:300]
            print(f"  [{done}/{total}] {name}: HTTP {r.status_code} {status}", flush=True)
    print("demo fleet uploaded; analyses continue on the jobs page", flush=True)


def seed_direct(settings: Any, org_id: str) -> None:
    """Seed without a server: register each flight through the service layer, analyse here."""
    from navhealth.db import make_engine, make_sessionmaker
    from navhealth.flights import service as flights_service
    from navhealth.flights import tasks
    from navhealth.flights.inspector import inspect_inline
    from navhealth.storage import RawStore

    plan = demo_plan()
    have = existing_flights(settings, org_id)
    engine = make_engine(settings.database_url)
    sessions = make_sessionmaker(engine)
    store = RawStore(settings.data_dir)
    ctx = tasks.init_context(settings)
    todo = [(i, j) for i, j in order(plan) if flight_name(plan, i, j) not in have]
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for n, (i, j) in enumerate(todo, start=1):
                path = simulate_zip(plan, i, j, Path(tmp) / "f.zip")
                writer = store.writer()
                writer.write(path.read_bytes())
                queued: list[str] = []
                with sessions.begin() as s:
                    flights_service.register_upload(
                        s,
                        org_id=org_id,
                        store=store,
                        upload=writer.finish(),
                        fields={},
                        idempotency_key=None,
                        uploaded_by="demo",
                        max_attempts=settings.max_attempts,
                        dispatch=queued.append,
                        inspect=inspect_inline,  # a one-off seeding process: read in place
                    )
                outcome = [tasks.run_job(job, ctx) for job in queued]
                print(f"  [{n}/{len(todo)}] {flight_name(plan, i, j)}: {outcome}", flush=True)
    finally:
        engine.dispose()


def _wait_healthy(base: str, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    import httpx

    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if proc.poll() is not None:
            raise SystemExit(f"navhealth serve exited with {proc.returncode}")
        try:
            if httpx.get(f"{base}/healthz", timeout=2).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.5)
    raise SystemExit(f"the server did not answer on {base} within {timeout:.0f} s")


def run(host: str = "127.0.0.1", port: int = 8000) -> int:
    """``make run``: migrate, accounts, serve, print the sign-in, seed through the API, serve on."""
    from navhealth.config import get_settings
    from navhealth.db import migrate

    settings = get_settings()
    migrate(settings.database_url)
    org_id, key = ensure_accounts(settings)
    base = f"http://{host}:{port}"
    env = dict(os.environ)
    env.setdefault("NAVHEALTH_COOKIE_SECURE", "false")  # plain http on the local machine
    exe = Path(sys.executable).with_name("navhealth")
    proc = subprocess.Popen([str(exe), "serve", "--host", host, "--port", str(port)], env=env)
    try:
        _wait_healthy(base, proc)
        print(credentials_text(base), flush=True)
        upload_all(base, key, settings, org_id)
        print(credentials_text(base), flush=True)
        return proc.wait()
    except KeyboardInterrupt:
        return 0
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m navhealth.dashboard.demo_fleet")
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="migrate, serve on 127.0.0.1:8000 and seed through the API")
    r.add_argument("--host", default="127.0.0.1")
    r.add_argument("--port", type=int, default=8000)
    sub.add_parser("seed", help="seed the demo fleet alone (analysed in this process)")
    args = ap.parse_args(argv)
    if args.cmd == "run":
        return run(args.host, args.port)
    from navhealth.config import get_settings
    from navhealth.db import migrate

    settings = get_settings()
    migrate(settings.database_url)
    org_id, _ = ensure_accounts(settings)
    seed_direct(settings, org_id)
    print(credentials_text("http://127.0.0.1:8000"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
