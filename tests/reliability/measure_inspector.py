"""The inspection process on the soak's near-limit case (docs/reliability.md, deliver 1).

Usage: ``PYTHONPATH=backend:. python tests/reliability/measure_inspector.py [recycle MiB]``.
Prints the first inspection's time (spawn + imports), the idle process's RSS and address
space, five inspections of a 600 s log against five in-process reads of it, and the
near-limit case: its time, and the process's peak and resident memory after it (or that it
was recycled).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT), str(ROOT / "backend")]

from tests.api.helpers import flight_zip  # noqa: E402
from tests.reliability import bombs  # noqa: E402

from navhealth.errors import InvalidFlightLog  # noqa: E402
from navhealth.flightlog import read_any  # noqa: E402
from navhealth.flightlog.limits import for_upload  # noqa: E402
from navhealth.flights.inspector import Inspector  # noqa: E402

MAX_UPLOAD_MB = 6.0  # the soak corpus server's


def _mib(pid: int, field: str) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1]) // 1024
    except OSError:
        pass
    return None


def main() -> None:
    recycle = float(sys.argv[1]) if len(sys.argv) > 1 else 512.0
    limits = for_upload(int(MAX_UPLOAD_MB * (1 << 20)))
    tmp = Path(tempfile.mkdtemp())
    near, ok = tmp / "near.zip", tmp / "ok.zip"
    size = int(8 * MAX_UPLOAD_MB * (1 << 20) * 0.9)
    head = b"t,dvx,dvy,dvz,dthx,dthy,dthz\n"
    near.write_bytes(bombs.v1_bomb("imu.csv", head + bombs.low_entropy(size)))
    ok.write_bytes(flight_zip(3))
    insp = Inspector(1, timeout_s=300, recycle_mb=recycle)
    try:
        t = time.monotonic()
        insp.inspect(ok, limits, {})
        print(f"first inspection (spawn + imports + read): {time.monotonic() - t:.2f} s")
        pid = insp.pids()[0]
        print(f"idle inspection process: RSS {_mib(pid, 'VmRSS')} MiB, "
              f"address space {_mib(pid, 'VmSize')} MiB")  # fmt: skip
        for name, read in (
            ("inspector", lambda: insp.inspect(ok, limits, {})),
            ("in place ", lambda: read_any(ok, limits=limits)),
        ):
            times = []
            for _ in range(5):
                t = time.monotonic()
                read()
                times.append(time.monotonic() - t)
            print(f"600 s log, {name}: " + ", ".join(f"{x:.3f}" for x in times) + " s")
        t = time.monotonic()
        try:
            insp.inspect(near, limits, {})
            print("near-limit: accepted?")
        except InvalidFlightLog:
            print(f"near-limit: 422 in {time.monotonic() - t:.2f} s")
        time.sleep(1)
        if pid in insp.pids():
            print(f"after it: same process, VmHWM {_mib(pid, 'VmHWM')} MiB, "
                  f"RSS {_mib(pid, 'VmRSS')} MiB")  # fmt: skip
        else:
            print(f"after it: process {pid} recycled (bound {recycle:g} MiB)")
    finally:
        insp.close()


if __name__ == "__main__":
    main()
