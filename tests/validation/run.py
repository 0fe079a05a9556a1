"""Long Monte-Carlo validations of the unified cycle (issues 3 and 4); writes docs/validation.md.

Usage::

    .venv/bin/python tests/validation/run.py --write docs/validation.md   # make validate
    .venv/bin/python tests/validation/run.py --only false_alarms          # one study
    .venv/bin/python tests/validation/run.py --quick                      # smoke test

A time budget (estimated per study) is printed first, progress while running. With
``--write`` the file is rewritten from the sections of the studies run; with ``--only`` the
sections of the other studies already in the file are kept.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import re
import sys
import time
import traceback
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))

from common import Check, Context, Section  # noqa: E402
from studies import STUDIES  # noqa: E402

INTRO = """# NavHealth — statistical validation

Monte-Carlo validations of the unified cycle on simulated flights whose truth is known (the
semi-natural model of issue 2): filter/smoother consistency and accuracy (issue 3), and false
alarms, failure localization, sensitivity, glitches and Gauss-Markov identification (issue 4).
Everything below is produced by `make validate` (`tests/validation/run.py --write
docs/validation.md`); one study alone: `.venv/bin/python tests/validation/run.py --only NAME`
(names: {names}). Only measured numbers are reported; every acceptance line quotes the issue.
Seeds are below 100 000, disjoint from the F_S calibration seeds (900 000–900 049) and from the
unit tests' seeds (< 10 000). Flights: the simulator's maneuvering profile, 100 Hz IMU, 10 Hz
GNSS, `mid-grade` true and filter model unless stated, default `CycleOptions` (Huber
robust mode and adaptive prior inflation on).

Last run: {date}, code {rev}, {hours:.0f} flight-hours in {runtime:.0f} s on {cpus} cores
({workers} worker processes). Summary: {summary}.
"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--only",
        action="append",
        metavar="NAME",
        help=f"run only this study (repeatable): {', '.join(STUDIES)}",
    )
    ap.add_argument("--quick", action="store_true", help="much smaller version (smoke test)")
    ap.add_argument("--write", metavar="PATH", help="write the markdown (figures beside it)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    args = ap.parse_args(argv)  # fmt: skip
    names = args.only or list(STUDIES)
    unknown = [n for n in names if n not in STUDIES]
    if unknown:
        ap.error(f"unknown study {unknown}; choose from {', '.join(STUDIES)}")

    out = Path(args.write) if args.write else None
    if out is not None and not out.is_absolute():
        out = Path.cwd() / out
    figdir = (out.parent if out else Path("/tmp")) / "figures" / "validation"
    if args.quick and out is None:
        figdir = Path("/tmp/navhealth-validation-quick")
    figdir.mkdir(parents=True, exist_ok=True)
    figrel = "figures/validation"

    print(f"time budget ({args.workers} workers, {'quick' if args.quick else 'full'}):")
    total = 0.0
    for n in names:
        p = STUDIES[n].plan(args.quick)
        est = p["cpu_s"] / max(1, args.workers)
        total += est
        print(f"  {n:16s} {p['flights']:4d} flights x {p['flight_s']:5.0f} s  ~{est:5.0f} s")
    print(f"  {'total':16s} ~{total / 60:.1f} min", flush=True)

    date = dt.datetime.now().strftime("%Y-%m-%d %H:%M")
    args.revision = _revision()  # the code the studies run: read before the document changes
    sections: dict[str, Section] = {}
    t_all = time.perf_counter()
    ex = ProcessPoolExecutor(args.workers) if args.workers > 1 else None
    try:
        for n in names:
            mod = STUDIES[n]
            print(f"[{n}] {mod.TITLE}", flush=True)
            t0 = time.perf_counter()
            ctx = Context(ex, args.quick, figdir, figrel, log=lambda s: print(s, flush=True))
            try:
                sec = mod.run(ctx)
            except Exception:  # a broken study must not lose the others' figures
                tb = traceback.format_exc()
                print(tb, flush=True)
                sec = Section(
                    n,
                    mod.TITLE,
                    "```\n" + tb + "```",
                    [Check("the study runs", False, "it raised; traceback below")],
                )
            sec.runtime_s = time.perf_counter() - t0
            sections[n] = sec
            for c in sec.checks:
                print("   ", c.line().replace("**", ""), flush=True)
            print(f"  done in {sec.runtime_s:.0f} s", flush=True)
            if out is not None:  # rewrite after every study: partial results survive
                write(out, sections, date, time.perf_counter() - t_all, args, partial=True)
    finally:
        if ex is not None:
            ex.shutdown()
    runtime = time.perf_counter() - t_all
    n_pass = sum(c.passed for s in sections.values() for c in s.checks)
    n_all = sum(len(s.checks) for s in sections.values())
    print(f"all done in {runtime:.0f} s: {n_pass}/{n_all} acceptance lines pass")
    if out is not None:
        write(out, sections, date, runtime, args)
        print(f"wrote {out}")
    return 0


def write(
    out: Path, sections: dict[str, Section], date: str, runtime: float, args, partial=False
) -> None:
    """Rewrite the document; keep the existing sections of studies not (yet) run."""
    old: dict[str, str] = {}
    if out.exists() and (args.only or partial):
        text = out.read_text()
        for m in re.finditer(r"<!-- study:(\w+) -->\n(.*?)<!-- /study -->", text, re.S):
            old[m.group(1)] = m.group(2)
    parts, hours, summ = [], 0.0, []
    for n in STUDIES:
        if n in sections:
            s = sections[n]
            body = s.markdown(
                date + (" (quick)" if args.quick else ""), getattr(args, "revision", "unknown")
            )
            hours += s.flight_hours
            ok = all(c.passed for c in s.checks)
            summ.append(f"{n} {'pass' if ok else 'FAIL'} ({sum(c.passed for c in s.checks)}/"
                        f"{len(s.checks)})")  # fmt: skip
        elif n in old:
            body = old[n]
            summ.append(f"{n} (kept from an earlier run)")
        else:
            continue
        parts.append(f"<!-- study:{n} -->\n{body}<!-- /study -->\n")
    intro = INTRO.format(
        names=", ".join(f"`{n}`" for n in STUDIES), date=date, hours=hours, runtime=runtime,
        cpus=os.cpu_count(), workers=args.workers, summary="; ".join(summ),
        rev=getattr(args, "revision", None) or _revision(),
    )  # fmt: skip
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(intro + "\n" + "\n".join(parts))


def _revision() -> str:
    """Short git commit of the tree, with '+local changes' when the tree is dirty."""
    import subprocess

    try:
        rev = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=ROOT,
            text=True,
            capture_output=True,
            timeout=10,
        ).stdout.strip()
        dirty = subprocess.run(
            # the documents this run rewrites are not the code it ran
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":!docs"],
            cwd=ROOT,
            text=True,
            capture_output=True,
            timeout=10,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{rev or 'unknown'}{' + local changes' if dirty.strip() else ''}"


if __name__ == "__main__":
    sys.exit(main())
