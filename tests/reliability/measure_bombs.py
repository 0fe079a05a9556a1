"""Peak traced memory and time of read_any on generated bombs (docs/reliability.md H1).

Run from the worktree root: ``PYTHONPATH=backend python tests/reliability/measure_bombs.py``.
"""

import pathlib
import sys
import tempfile
import time
import tracemalloc

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2]))
from tests.reliability import bombs

from navhealth.flightlog import FlightLogError, read_any

MIB = 1 << 20
cases = {
    "rtklib ratio bomb 32 MiB": bombs.rtklib_bomb(32 * MIB),
    "kfgins ratio bomb 32 MiB": bombs.kfgins_bomb(32 * MIB),
    "v1 ratio bomb 32 MiB": bombs.v1_bomb("imu.csv", bombs.repeat(b"t\n", b"0,0,0\n", 32 * MIB)),
    "100000 empty members": bombs.many_empty_members(100_000),
}
d = pathlib.Path(tempfile.mkdtemp())
for name, blob in cases.items():
    p = d / "x.zip"
    p.write_bytes(blob)
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        read_any(p)
        msg = "read?!"
    except FlightLogError as e:
        msg = str(e.problems[0])[:90]
    dt = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    sent = len(blob) / 1024
    print(f"{name:28s} sent {sent:8.0f} kB  peak {peak / MIB:8.1f} MiB  {dt:6.2f} s  {msg}")
