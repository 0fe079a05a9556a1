"""Page load time in Chromium (issue 17 item 2): target ≤ 1 s until the figures are drawn.

Pages: the aircraft page of a tail with 200 analysed flights, and the flight page of a 1 h
flight. The data go **through the real ingest path** once: `navhealth serve` in a subprocess,
every log uploaded with `POST /api/v1/flights` and analysed by the server's own pool, cached
under ``var/bench-pages/`` (database + data dir) so that a rerun only measures. Seeding is
resumable: flights already stored are skipped (the upload answers 200 for known content).

Measured with Playwright driving Debian's Chromium (``/usr/bin/chromium``, as tests/e2e): the
wall time from ``page.goto`` until the page has loaded (``load``: HTML, scripts, style sheet)
and every figure the page shows open has its plotly SVG; figures in closed sections are not
drawn until opened, by design. (Not Playwright's ``networkidle``, which adds 0.5 s of quiet
by its definition.) Cold: the first load in a new browser context, nothing cached; warm: the
median of :data:`REPEAT` later loads, plotly.js from the browser's cache, as when moving
between pages. Baseline in the same run: the fleet page's HTML alone (one request).
Set ``NAVHEALTH_BENCH_PAGES_DIR`` to seed elsewhere; delete the folder to seed afresh.
"""

from __future__ import annotations

import dataclasses
import io
import os
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CACHE = Path(os.environ.get("NAVHEALTH_BENCH_PAGES_DIR", ROOT / "var" / "bench-pages"))
CHROMIUM = "/usr/bin/chromium"
TARGET_S = 1.0
REPEAT = 5
TAIL, N_FLIGHTS = "BENCH-200", 200
LONG_TAIL = "BENCH-1H"
#: distinct simulated logs the 200 flights cycle through (each upload is still its own file:
#: its manifest names its own flight and start time)
N_BASE = 10
USER, PASSWORD = "bench-pages", "bench-pages-pw-1"
#: every figure of the page that is shown (not inside a closed <details>) has been drawn
DRAWN_JS = """() => Array.from(document.querySelectorAll('.fig[data-figure]'))
    .filter(e => !e.closest('details:not([open])'))
    .every(e => e.querySelector('svg.main-svg'))"""


def _env(cache: Path) -> dict[str, str]:
    return {
        **os.environ,
        "NAVHEALTH_DATABASE_URL": f"sqlite:///{cache / 'navhealth.db'}",
        "NAVHEALTH_DATA_DIR": str(cache / "data"),
        "NAVHEALTH_COOKIE_SECURE": "false",
        "NAVHEALTH_POOL_WORKERS": "2",
        "NAVHEALTH_SECRET_KEY": "bench-pages-secret",
    }


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Server:
    """``navhealth serve`` on the cached database, in a subprocess."""

    def __init__(self, cache: Path) -> None:
        import httpx

        self.port = _free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.log = open(cache / "server.log", "a")  # noqa: SIM115 - closed in stop()
        exe = Path(sys.executable).with_name("navhealth")
        self.proc = subprocess.Popen(
            [str(exe), "serve", "--host", "127.0.0.1", "--port", str(self.port)],
            env=_env(cache),
            stdout=self.log,
            stderr=subprocess.STDOUT,
        )
        t0 = time.monotonic()
        while True:
            try:
                if httpx.get(f"{self.base}/healthz", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            if self.proc.poll() is not None or time.monotonic() - t0 > 120:
                self.stop()
                raise RuntimeError(f"server did not start; see {cache / 'server.log'}")
            time.sleep(0.3)

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        self.log.close()


def _setup(cache: Path) -> str:
    """Migrate the cached database and create the organisation, user and key once."""
    from navhealth.accounts import service as accounts
    from navhealth.all_models import import_models
    from navhealth.db import make_engine, make_sessionmaker, migrate

    cache.mkdir(parents=True, exist_ok=True)
    url = _env(cache)["NAVHEALTH_DATABASE_URL"]
    migrate(url)
    import_models()
    key_file = cache / "api-key"
    if key_file.exists():
        return key_file.read_text().strip()
    engine = make_engine(url)
    try:  # a folder left with an organisation but no key file: delete the folder
        with make_sessionmaker(engine).begin() as s:
            org = accounts.create_org(s, name="bench-pages")
            accounts.create_user(s, org=org, username=USER, password=PASSWORD, role="engineer")
            _, key = accounts.create_api_key(s, org=org, name="seed", scopes=["upload", "read"])
    finally:
        engine.dispose()
    key_file.write_text(key)
    return key_file.read_text().strip()


def _logs() -> list[tuple[str, bytes]]:
    """(name, bytes) of every log to upload: 200 flights of one tail, one 1 h flight."""
    from navhealth.flightlog import write_flightlog
    from navhealth.simulation import simulate_flight

    def zipped(log) -> bytes:
        buf = io.BytesIO()
        write_flightlog(buf, log)
        return buf.getvalue()

    base = []
    for k in range(N_BASE):  # two of them with an accelerometer fault: trends that move
        faults = ["accel_x:step:200:8sigma"] if k in (6, 9) else []
        base.append(
            simulate_flight(
                duration_s=600.0, seed=900 + k, imu_hz=50.0, gnss_hz=5.0, tail=TAIL,
                flight_id=f"{TAIL}-base", imu_serial="IMU-BENCH-1", faults=faults,
            )
        )  # fmt: skip
    out = []
    for j in range(N_FLIGHTS):
        log = base[j % N_BASE]
        day, hour = divmod(6 * j, 24)
        m = dataclasses.replace(
            log.manifest,
            flight_id=f"{TAIL}-{j + 1:04d}",
            start_utc=f"2026-{1 + day // 28:02d}-{1 + day % 28:02d}T{hour:02d}:00:00Z",
        )
        out.append((f"{TAIL}-{j + 1:04d}.zip", zipped(dataclasses.replace(log, manifest=m))))
    long = simulate_flight(duration_s=3600.0, seed=990, tail=LONG_TAIL, flight_id=f"{LONG_TAIL}-1")
    out.append((f"{LONG_TAIL}-1.zip", zipped(long)))
    return out


def seed(cache: Path = CACHE) -> None:
    """Upload and analyse every log through the server (skips what is already stored)."""
    import httpx

    key = _setup(cache)
    marker = cache / "seeded"
    if marker.exists():
        return
    print(f"seeding {cache} through the upload API (once; later runs reuse it)", flush=True)
    t0 = time.monotonic()
    logs = _logs()
    print(f"  {len(logs)} logs simulated in {time.monotonic() - t0:.0f} s", flush=True)
    server = _Server(cache)
    auth = {"Authorization": f"Bearer {key}"}
    try:
        jobs = []
        with httpx.Client(base_url=server.base, headers=auth, timeout=120) as c:
            for name, data in logs:
                r = c.post("/api/v1/flights", files={"file": (name, data, "application/zip")})
                assert r.status_code in (200, 202), r.text
                jobs.append(r.json()["job"])
            for n, job in enumerate(jobs):
                while (body := c.get(f"/api/v1/jobs/{job}").json())["status"] not in (
                    "succeeded",
                    "failed",
                ):
                    time.sleep(1.0)
                assert body["status"] == "succeeded", body
                if n % 20 == 19:
                    print(
                        f"  {n + 1}/{len(jobs)} analysed, {time.monotonic() - t0:.0f} s", flush=True
                    )
    finally:
        server.stop()
    marker.write_text(f"{len(jobs)} flights, seeded in {time.monotonic() - t0:.0f} s\n")
    print(f"  seeded in {time.monotonic() - t0:.0f} s", flush=True)


def _load(page, url: str) -> float:
    t0 = time.perf_counter()
    page.goto(url, wait_until="load")  # the HTML, plotly.js, app.js and the style sheet
    page.wait_for_function(DRAWN_JS, timeout=60_000)
    return time.perf_counter() - t0


def _signed_in(browser, base: str):
    ctx = browser.new_context(viewport={"width": 1400, "height": 1000})
    page = ctx.new_page()
    page.goto(f"{base}/login")
    page.fill("input[name=username]", USER)
    page.fill("input[name=password]", PASSWORD)
    page.click("button[type=submit]")
    page.wait_for_url(f"{base}/")
    return ctx


def _measure(browser, base: str, url: str) -> tuple[float, float, float, float, int, int]:
    """(cold s, warm median s, warm max s, HTML s, figures drawn, figures on the page).

    Cold: the first load in a new browser context (nothing cached, plotly.js fetched and
    compiled); warm: later loads of the same page (plotly.js from the browser's cache, as
    when an engineer moves between pages), median of :data:`REPEAT` after one more.
    """
    ctx = _signed_in(browser, base)
    page = ctx.pages[0]
    cold = _load(page, base + url)
    _load(page, base + url)
    warm = [_load(page, base + url) for _ in range(REPEAT)]
    n_figs = page.eval_on_selector_all(".fig[data-figure]", "e => e.length")
    shown = page.eval_on_selector_all(".fig[data-drawn]", "e => e.length")
    html = statistics.median(_html(page, base + url) for _ in range(3))
    ctx.close()
    return cold, statistics.median(warm), max(warm), html, shown, n_figs


def main() -> None:
    import httpx

    if not Path(CHROMIUM).is_file():
        print(f"skipped: {CHROMIUM} is absent (`make e2e-deps`)")
        return
    from playwright.sync_api import sync_playwright

    seed(CACHE)
    key = (CACHE / "api-key").read_text().strip()
    server = _Server(CACHE)
    try:
        auth = {"Authorization": f"Bearer {key}"}
        api = f"{server.base}/api/v1/aircraft"
        long_flight = httpx.get(f"{api}/{LONG_TAIL}/flights", headers=auth).json()["flights"][0]
        n_flights = httpx.get(f"{api}/{TAIL}/flights", headers=auth).json()["total"]
        pages = [
            (f"aircraft page ({n_flights} flights)", f"/aircraft/{TAIL}"),
            ("flight page (1 h flight)", f"/flights/{long_flight['id']}"),
        ]
        rows = []
        with sync_playwright() as p:
            browser = p.chromium.launch(
                executable_path=CHROMIUM, args=["--headless", "--no-sandbox"]
            )
            for name, url in pages:
                rows.append((name, *_measure(browser, server.base, url)))
            ctx = _signed_in(browser, server.base)
            _html(ctx.pages[0], f"{server.base}/")
            base = statistics.median(_html(ctx.pages[0], f"{server.base}/") for _ in range(REPEAT))
            ctx.close()
            browser.close()
    finally:
        server.stop()
    print(
        f"{'page (Chromium, until figures drawn)':34s} {'cold s':>7s} {'warm s':>7s} "
        f"{'max s':>6s} {'HTML s':>7s} {'drawn/figs':>10s} {'target':>7s}"
    )
    for name, cold, warm, worst, html, shown, n_figs in rows:
        verdict = "meets" if warm <= TARGET_S else "MISSES"
        print(
            f"{name:34s} {cold:7.2f} {warm:7.2f} {worst:6.2f} {html:7.2f} "
            f"{f'{shown}/{n_figs}':>10s} {TARGET_S:6.1f}s  warm {verdict}, cold "
            f"{'meets' if cold <= TARGET_S else 'MISSES'}"
        )
    print(f"{'baseline: fleet page HTML alone':34s} {base:7.2f}")


def _html(page, url: str) -> float:
    t0 = time.perf_counter()
    r = page.request.get(url)
    assert r.status == 200, (url, r.status)
    r.body()
    return time.perf_counter() - t0


if __name__ == "__main__":
    if sys.argv[1:] == ["seed"]:
        seed(CACHE)
    else:
        main()
