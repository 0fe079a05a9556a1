"""Soak 1's API half alone on one backend: the corpus uploaded to a real ``navhealth serve``.

Usage (from the repository root; ``before`` figures with an exported older tree as ROOT)::

    PYTHONPATH=backend:. .venv/bin/python tests/soak/api_only.py [sqlite|postgresql] [out.json]

Prints what ``make soak`` tabulates (statuses, half-stored, peak RSS of the API process above
idle and the largest peaks) without the reader half or the report; the JSON keeps every
case's answer (first 100 characters) to compare two runs.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT), str(ROOT / "backend")]

from tests.soak import corpus, damaged  # noqa: E402
from tests.soak.run import MAX_UPLOAD_MB  # noqa: E402


def main() -> None:
    kind = sys.argv[1] if len(sys.argv) > 1 else "sqlite"
    cases, notes = corpus.build(int(MAX_UPLOAD_MB * (1 << 20)))
    print(f"{len(cases)} cases {notes}", flush=True)
    work = Path(tempfile.mkdtemp(prefix="soak-api-only-"))
    t = time.monotonic()
    r = damaged.run_api(kind, cases, MAX_UPLOAD_MB, work, lambda m: print(" ", m, flush=True))
    print(f"{time.monotonic() - t:.0f} s")
    for k in ("statuses", "bad", "expected_miss", "half_stored", "tracebacks", "idle_mib",
              "end_mib", "peak_mib", "top_peaks"):  # fmt: skip
        print(k, json.dumps(r[k]))
    if len(sys.argv) > 2:
        Path(sys.argv[2]).write_text(json.dumps(r, indent=1, default=str))


if __name__ == "__main__":
    main()
