"""``make soak`` rewrites only its generated part of docs/reliability.md (fast; no servers)."""

from __future__ import annotations

from tests.soak import report

META = {"date": "2026-12-17 22:00 UTC", "rev": "abc1234", "backends": ["sqlite"]}
DOC = "# Reliability\n\n## H1 — hand-written\n\ntext\n\n## Not done (issue 16)\n\nrest\n"


def test_first_write_goes_before_not_done_and_keeps_the_hand_written_sections():
    out = report.merge(DOC, {"corpus": "### Soak 1\nfigures"}, META, 60.0)
    assert out.index("## H1 — hand-written") < out.index(report.BEGIN)
    assert out.index(report.END) < out.index("## Not done (issue 16)")
    assert "text\n" in out and "rest\n" in out and "### Soak 1\nfigures" in out


def test_a_section_run_alone_replaces_its_block_and_keeps_the_others():
    first = report.merge(DOC, {"corpus": "### Soak 1\nold", "load": "### Soak 2\nkept"}, META, 60.0)
    second = report.merge(first, {"corpus": "### Soak 1\nnew"}, META, 30.0)
    assert "new" in second and "old" not in second and "### Soak 2\nkept" in second
    assert second.count(report.BEGIN) == 1 and second.count("## Not done (issue 16)") == 1
    assert second.index("### Soak 1") < second.index("### Soak 2")


def test_markers_quoted_in_prose_are_not_the_generated_part():
    doc = DOC.replace("text\n", f"quoted `{report.BEGIN}` and `{report.END}` here\n")
    first = report.merge(doc, {"corpus": "### Soak 1\nold"}, META, 60.0)
    second = report.merge(first, {"corpus": "### Soak 1\nnew"}, META, 30.0)
    assert f"quoted `{report.BEGIN}` and `{report.END}` here\n" in second
    assert "old" not in second and second.count("### Soak 1") == 1
