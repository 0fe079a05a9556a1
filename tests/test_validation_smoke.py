"""Smoke test of the Monte-Carlo validation driver (the studies themselves run in make validate)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

RUN = Path(__file__).resolve().parent / "validation" / "run.py"


def _run(*args: str, timeout: float) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(RUN), *args], capture_output=True, text=True,
                          timeout=timeout)  # fmt: skip


def test_help_lists_the_studies():
    p = _run("--help", timeout=60)
    assert p.returncode == 0, p.stderr
    for name in ("consistency", "false_alarms", "identification", "--quick", "--write"):
        assert name in p.stdout


def test_unknown_study_is_refused():
    p = _run("--only", "no_such_study", timeout=60)
    assert p.returncode == 2
    assert "unknown study" in p.stderr


def test_one_study_quick(tmp_path):
    """The accuracy study in --quick mode (one 10-min flight) runs and meets its acceptance."""
    out = tmp_path / "validation.md"
    p = _run("--quick", "--only", "accuracy", "--workers", "1", "--write", str(out), timeout=30)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "time budget" in p.stdout
    assert "2/2 acceptance lines pass" in p.stdout, p.stdout
    text = out.read_text()
    assert "smoothed horizontal position RMS <= 0.5 m" in text
    assert "run.py --only accuracy" in text
