"""Lines a damaged real DataFlash log prints to stdout/stderr (docs/reliability.md, L).

Run from the worktree root with the shared data present:
``PYTHONPATH=backend python tests/reliability/measure_parser_output.py 2>err.txt; wc -l err.txt``
"""

import random
import sys
from pathlib import Path

from navhealth.flightlog import FlightLogError, read_any

DATA = Path(sys.argv[1] if len(sys.argv) > 1 else "/work/shared/data")
blob = bytearray((DATA / "ardupilot-erlerobot-logs/pxf/copter/10-11-2014/105.BIN").read_bytes())
rng = random.Random(1)
for _ in range(2000):  # 2 000 random bytes changed
    blob[rng.randrange(2000, len(blob))] = rng.randrange(256)
try:
    read_any(bytes(blob))
    print("read")
except FlightLogError as exc:
    print(str(exc).splitlines()[1])
