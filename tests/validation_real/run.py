"""Validation of the unified cycle on real flight logs (issue 7 deliverable 3).

Usage::

    .venv/bin/python tests/validation_real/run.py --write docs/validation-real.md
    .venv/bin/python tests/validation_real/run.py --only glitch181  # one study
    .venv/bin/python tests/validation_real/run.py --quick  # smoke run

Reads the third-party logs in ../shared/data (never copied into the project); exits with a
message when they are absent. Figures go to ``figures/real/`` beside the written markdown.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))

import study_ansfl  # noqa: E402
import study_fleet  # noqa: E402
import study_glitch181  # noqa: E402
import study_px4  # noqa: E402
import study_rtklib  # noqa: E402
from vr_common import DATA, have_data  # noqa: E402

STUDIES = {m.NAME: m for m in (study_rtklib, study_glitch181, study_fleet, study_px4, study_ansfl)}

INTRO = """# NavHealth — validation on real flight logs

Real public IMU + GNSS logs from `../shared/data` (third-party, see each folder's SOURCE.md;
never copied into the project) run through the readers and the unified cycle. Produced by
`make validate-real` (`.venv/bin/python tests/validation_real/run.py --write
docs/validation-real.md`); one study alone: `--only NAME` ({names}). Only measured numbers are
reported. The regression bounds in `tests/test_validation_real_smoke.py` are **regression
guards** (about 1.5 × the values measured here), not accuracy claims.

Last run: {date}, {runtime:.0f} s on {cpus} cores (Python {py}).

Checks: {summary}.
"""


NOT_COVERED = """
## Not covered here

- No study has an independent attitude reference (none of these logs carries one).
"""


@dataclass
class Context:
    quick: bool
    figdir: Path | None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", action="append", metavar="NAME", help=", ".join(STUDIES))
    ap.add_argument("--quick", action="store_true", help="smaller grids (smoke run)")
    ap.add_argument("--write", metavar="PATH", help="write the markdown (figures beside it)")
    args = ap.parse_args(argv)
    names = args.only or list(STUDIES)
    bad = [n for n in names if n not in STUDIES]
    if bad:
        ap.error(f"unknown study {bad}; choose from {', '.join(STUDIES)}")
    if not have_data():
        print(f"real data not found in {DATA}: nothing to validate", file=sys.stderr)
        return 2
    out = Path(args.write) if args.write else None
    if out is not None and not out.is_absolute():
        out = Path.cwd() / out
    figdir = (out.parent / "figures" / "real") if out else Path("/tmp/navhealth-validation-real")
    ctx = Context(quick=args.quick, figdir=figdir)
    t0 = time.time()
    sections = []
    for n in names:
        t1 = time.time()
        print(f"[{n}] running ...", flush=True)
        sec = STUDIES[n].run(ctx)
        print(f"[{n}] {time.time() - t1:.0f} s", flush=True)
        for line, ok in sec.checks:
            print(f"  {'PASS' if ok else 'FAIL'}  {line}")
        sections.append(sec)
    runtime = time.time() - t0
    checks = [c for s in sections for c in s.checks]
    summary = f"{sum(ok for _, ok in checks)} of {len(checks)} pass" + "".join(
        f"; FAIL: {line}" for line, ok in checks if not ok
    )
    text = INTRO.format(
        names=", ".join(STUDIES),
        date=dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        runtime=runtime,
        cpus=os.cpu_count(),
        py=platform.python_version(),
        summary=summary,
    )
    text += "\n" + "\n\n".join(s.markdown for s in sections) + "\n" + NOT_COVERED
    if out is not None:
        out.write_text(text, encoding="utf-8")
        print(f"wrote {out}")
    else:
        print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
