"""Run every benchmark (``tests/benchmarks/bench_*.py``): ``make bench``.

Each module's ``main()`` prints its own table: the measured figure, its target, and the ratio
against a baseline measured in the same run (never against a number remembered from elsewhere).
"""

from __future__ import annotations

import importlib.util
import sys
import time
import traceback
from pathlib import Path


def main(argv: list[str]) -> int:
    here = Path(__file__).resolve().parent
    wanted = set(argv)
    failed = []
    for path in sorted(here.glob("bench_*.py")):
        if wanted and path.stem not in wanted and path.stem.removeprefix("bench_") not in wanted:
            continue
        print(f"\n=== {path.stem} ===", flush=True)
        spec = importlib.util.spec_from_file_location(path.stem, path)
        assert spec and spec.loader
        module = importlib.util.module_from_spec(spec)
        t0 = time.perf_counter()
        try:
            spec.loader.exec_module(module)
            module.main()
        except Exception:  # a broken benchmark must not hide the others
            traceback.print_exc()
            failed.append(path.stem)
        print(f"({path.stem}: {time.perf_counter() - t0:.1f} s wall)", flush=True)
    if failed:
        print(f"\nbenchmarks that raised: {', '.join(failed)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
