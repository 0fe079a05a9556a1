"""``make soak``: the statistical reliability runs of issue 16; figures into docs/reliability.md.

Usage::

    .venv/bin/python tests/soak/run.py --write docs/reliability.md   # make soak
    .venv/bin/python tests/soak/run.py --only corpus                 # one section, printed
    .venv/bin/python tests/soak/run.py --quick                       # smoke test (minutes)

Sections (names for ``--only``): ``corpus`` (≥ 200 damaged logs through the reader and the
API, per backend), ``load`` (20 uploaders + 10 readers for 150 s, idle after; login flood),
``kills`` (random SIGKILLs of the server during ingest; pool-process kills). A time budget
per section is printed first, progress while running. PostgreSQL runs when
``NAVHEALTH_TEST_DATABASE_URL`` is set or 127.0.0.1:5432 answers (a throwaway database is
created per section and dropped). With ``--write`` the generated part of the file (between
``<!-- soak:begin -->`` and ``<!-- soak:end -->``) is rewritten, one block per section run;
blocks of sections not run are kept, the hand-written sections around it are untouched.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(ROOT / "backend"))

from tests.soak import report  # noqa: E402
from tests.soak.server import postgres_url  # noqa: E402

MAX_UPLOAD_MB = 6.0  # corpus server's upload limit: bombs and near-limit cases relative to it

SECTIONS = ("corpus", "load", "kills")


def plan(name: str, backends: list[str], quick: bool, idle_s: float) -> float:
    """Estimated seconds of a section on this 2-core machine (measured on the first runs)."""
    if name == "corpus":
        return 60 + 30 + (25 if quick else 75) * len(backends)
    if name == "load":
        per = 130 if quick else 150 + idle_s + 70
        return per * len(backends) + (0 if quick else 60)
    rounds = {"sqlite": 30, "postgresql": 10}
    return sum((3 if quick else rounds[b]) * 13 for b in backends) + (0 if quick else 80)


class LoadSampler:
    """The machine's 1-minute load average every 5 s during a section (the machine is shared:
    the figures are read with it)."""

    def __init__(self) -> None:
        self.samples = [os.getloadavg()[0]]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(5.0):
            self.samples.append(os.getloadavg()[0])

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(10)
        self.samples.append(os.getloadavg()[0])

    def summary(self) -> dict[str, float]:
        return {"start": self.samples[0], "max": max(self.samples), "end": self.samples[-1]}


def revision() -> str:
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=ROOT,
            capture_output=True,
            text=True,
        ).stdout.strip()
        return rev + ("+uncommitted changes" if dirty else "")
    except OSError:
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", action="append", choices=SECTIONS, help="run only this section")
    ap.add_argument("--quick", action="store_true", help="much smaller version (smoke test)")
    ap.add_argument("--write", metavar="PATH", help="rewrite the generated part of this file")
    ap.add_argument(
        "--idle",
        type=float,
        default=60.0,
        help="idle seconds after the load (issue: 2 min; 60 s keeps make soak within 30 min)",
    )
    ap.add_argument("--no-postgres", action="store_true", help="SQLite only")
    args = ap.parse_args(argv)
    names = args.only or list(SECTIONS)
    backends = ["sqlite"]
    pg = None if args.no_postgres else postgres_url()
    if pg:
        backends.append("postgresql")
    workdir = Path(tempfile.mkdtemp(prefix="navhealth-soak-"))
    budgets = {n: plan(n, backends, args.quick, args.idle) for n in names}
    print(f"make soak: backends {', '.join(backends)}; work directory {workdir}")
    if not pg:
        print("  (no PostgreSQL: NAVHEALTH_TEST_DATABASE_URL unset and 127.0.0.1:5432 silent)")
    print("time budget:")
    for n in names:
        print(f"  {n:8s} ~{budgets[n] / 60:5.1f} min")
    print(f"  total    ~{sum(budgets.values()) / 60:5.1f} min (issue 16: make soak <= 30 min)")
    meta = {
        "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "rev": revision(),
        "cpus": os.cpu_count(),
        "backends": backends,
        "quick": args.quick,
        "command": "make soak"
        if not args.only
        else "tests/soak/run.py --only " + " --only ".join(names),
    }
    blocks: dict[str, str] = {}
    t_all = time.monotonic()
    failed = False
    for n in names:
        t0 = time.monotonic()
        print(f"\n== {n} (budget ~{budgets[n] / 60:.1f} min) ==", flush=True)

        def progress(msg: str, t0: float = t0) -> None:
            print(f"  [{time.monotonic() - t0:6.0f} s] {msg}", flush=True)

        sampler = LoadSampler()
        try:
            results = SECTION_RUN[n](backends, workdir, progress, args)
        except Exception:  # noqa: BLE001 - report the section as failed, run the others
            traceback.print_exc()
            failed = True
            continue
        finally:
            sampler.stop()
        results["loadavg"] = sampler.summary()
        took = time.monotonic() - t0
        results["seconds"] = took
        results["budget"] = budgets[n]
        (workdir / f"{n}.json").write_text(json.dumps(results, indent=1, default=str))
        block = report.SECTION_TEXT[n](results, meta)
        blocks[n] = block
        print(block)
        print(f"== {n}: {took / 60:.1f} min (budget {budgets[n] / 60:.1f}) ==", flush=True)
    total = time.monotonic() - t_all
    print(f"\nmake soak: {total / 60:.1f} min in all; results in {workdir}")
    if args.write and blocks:
        out = Path(args.write)
        out.write_text(report.merge(out.read_text(), blocks, meta, total))
        print(f"wrote {out}")
    if not failed:  # keep the JSON results, drop the databases and data directories
        for d in workdir.glob("soak-*"):
            shutil.rmtree(d, ignore_errors=True)
    return 1 if failed else 0


def _corpus(backends, workdir, progress, args) -> dict[str, Any]:
    from tests.soak import corpus, damaged

    max_bytes = int(MAX_UPLOAD_MB * (1 << 20))
    t = time.monotonic()
    cases, notes = corpus.build(max_bytes)
    if args.quick:
        cases = cases[::8]
    progress(f"corpus built: {len(cases)} cases in {time.monotonic() - t:.0f} s")
    out: dict[str, Any] = {"n": len(cases), "notes": notes, "max_upload_mb": MAX_UPLOAD_MB}
    out["kinds"] = {}
    for c in cases:
        out["kinds"][c.kind] = out["kinds"].get(c.kind, 0) + 1
    out["reader"] = damaged.run_reader(cases, max_bytes, progress)
    progress(f"reader: {out['reader']['outcomes']}")
    out["api"] = []
    for kind in backends:
        r = damaged.run_api(kind, cases, MAX_UPLOAD_MB, workdir, progress)
        progress(f"API {kind}: {r['statuses']}, peak {r['peak_mib']}")
        out["api"].append(r)
    return out


def _load(backends, workdir, progress, args) -> dict[str, Any]:
    from tests.soak import load

    out: dict[str, Any] = {"runs": []}
    for kind in backends:
        kw = dict(duration_s=40.0, idle_s=20.0) if args.quick else dict(idle_s=args.idle)
        out["runs"].append(load.run_load(kind, workdir, progress, **kw))
    if not args.quick:
        progress("login flood (tests/reliability/measure_login_flood.py)")
        out["flood"] = load.run_login_flood(progress)
        progress(f"login flood: {out['flood']}")
    return out


def _kills(backends, workdir, progress, args) -> dict[str, Any]:
    from tests.soak import kills

    rounds = {"sqlite": 30, "postgresql": 10}
    out: dict[str, Any] = {"runs": []}
    for kind in backends:
        out["runs"].append(
            kills.run_kills(kind, 3 if args.quick else rounds[kind], workdir, progress)
        )
    if not args.quick:
        progress("pool-process kills (tests/reliability/measure_job_kills.py 30 0.2)")
        out["job_kills"] = kills.run_job_kills(30, 0.2)
        progress(f"pool-process kills: {out['job_kills']}")
    return out


SECTION_RUN = {"corpus": _corpus, "load": _load, "kills": _kills}

if __name__ == "__main__":
    raise SystemExit(main())
