"""Markdown of the soak sections: measured figures, pass/fail computed from them.

Every verdict below is computed from the numbers of the run against the criterion quoted
from issue 16; nothing here is written by hand after the fact.
"""

from __future__ import annotations

import re
from typing import Any

BEGIN, END = "<!-- soak:begin -->", "<!-- soak:end -->"
RSS_LIMIT_MIB = 256  # issue 16 deliver 1: API-process peak RSS <= 256 MB above idle
READ_P99_S = 1.0  # deliver 2: read p99 <= 1 s
IDLE_GROWTH_MIB = 5.0  # "no memory growth": allocator noise allowance, stated with the figure
HEALTHZ_S = 1.0  # login flood: /healthz < 1 s


def _v(ok: bool) -> str:
    return "**pass**" if ok else "**FAIL**"


def _stamp(meta: dict[str, Any], r: dict[str, Any]) -> str:
    la = r.get("loadavg")
    load = (
        f"; machine load average (1 min, other work included) {la['start']:.1f} at the start, "
        f"{la['max']:.1f} at most, {la['end']:.1f} at the end"
        if la
        else ""
    )
    return (
        f"_Run {meta['date']}, code {meta['rev']}, `{meta['command']}`"
        f"{' (--quick)' if meta['quick'] else ''}, {meta['cpus']} cores; section "
        f"{r['seconds'] / 60:.1f} min (budget {r['budget'] / 60:.1f}){load}._"
    )


def corpus_text(r: dict[str, Any], meta: dict[str, Any]) -> str:
    rd = r["reader"]
    kinds = ", ".join(f"{k} {n}" for k, n in sorted(r["kinds"].items()))
    lines = [
        "### Soak 1 — damaged-log corpus (deliver 1)",
        "",
        _stamp(meta, r),
        "",
        f"{r['n']} generated damaged logs (`tests/soak/corpus.py`): {kinds}. Upload limit "
        f"of the server and of the reader's limits: {r['max_upload_mb']:g} MB "
        f"(`NAVHEALTH_MAX_UPLOAD_MB`), so the expansion limit is 8 × that = "
        f"{8 * r['max_upload_mb']:g} MiB and the near-limit cases are 0.9 × and 1.05 × it."
        + (f" Absent: {'; '.join(r['notes'])}." if r["notes"] else ""),
        "",
        f"**Reader** (`read_any` with the API's limits, in the soak process): outcomes "
        f"{rd['outcomes']}; unhandled exceptions {len(rd['unhandled'])} "
        f"{_v(not rd['unhandled'])}; peak RSS above the case's start "
        f"{rd['peak_mib'][0]} MiB ({rd['peak_mib'][1]}); slowest case {rd['slowest'][0]:.1f} s "
        f"({rd['slowest'][1]}); {rd['seconds']:.0f} s in all."
        + (
            " Largest peaks: " + ", ".join(f"{mib} MiB `{key}`" for mib, key in rd["top_peaks"])
            if rd.get("top_peaks")
            else ""
        ),
    ]
    for u in rd["unhandled"][:10]:
        lines.append(f"  * unhandled: `{u}`")
    lines += [
        "",
        "**API** (`navhealth serve` with a local pool of 1, a fresh database per backend; "
        "each case uploaded as multipart `file` with its form fields; peak = `VmHWM` of the "
        "API process, reset before each case, minus its RSS at idle after a warm-up upload of "
        "the first two cases, so the intact v1 log is then a 200 duplicate):",
        "",
        "| backend | statuses | 5xx / no answer | tracebacks in server log | half-stored "
        f"(rows, jobs, raw, temp, unreadable) | peak RSS above idle (≤ {RSS_LIMIT_MIB} MiB) | "
        "unit mismatches 422 | time |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for a in r["api"]:
        h = a["half_stored"]
        bad = len(a["bad"])
        half = sum(abs(v) for v in h.values())
        units = r["kinds"].get("unit mismatch", 0)
        lines.append(
            f"| {a['kind']} | {a['statuses']} | {bad} {_v(bad == 0)} | {a['tracebacks']} "
            f"{_v(a['tracebacks'] == 0)} | {', '.join(str(v) for v in h.values())} "
            f"{_v(half == 0)} | {a['peak_mib'][0]} MiB, `{a['peak_mib'][1]}` (idle "
            f"{a['idle_mib']:.0f} MiB, end {a['end_mib']:.0f}) "
            f"{_v(a['peak_mib'][0] <= RSS_LIMIT_MIB)} "
            f"| {units - len(a['expected_miss'])}/{units} {_v(not a['expected_miss'])} "
            f"| {a['seconds']:.0f} s |"
        )
    for a in r["api"]:
        top = ", ".join(f"{mib} MiB `{key}`" for mib, key in a.get("top_peaks", []))
        if top:
            lines.append(f"  * {a['kind']}: largest peaks above idle: {top}")
        for b in a["bad"][:10]:
            lines.append(f"  * {a['kind']}: `{b}`")
        for b in a["expected_miss"]:
            lines.append(f"  * {a['kind']}: `{b}`")
    lines += ["", "Statuses per kind of damage (first backend):", ""]
    first = r["api"][0] if r["api"] else {"by_kind": {}}
    for k, v in first["by_kind"].items():
        lines.append(f"* {k}: {v}")
    return "\n".join(lines)


def load_text(r: dict[str, Any], meta: dict[str, Any]) -> str:
    lines = [
        "### Soak 2 — concurrent uploads and reads; login flood (deliver 2)",
        "",
        _stamp(meta, r),
        "",
    ]
    for x in r["runs"]:
        growth = x["rss_idle_end_mib"] - x["rss_idle_start_mib"]
        lines += [
            f"**{x['kind']}**: {x['uploaders']} uploaders of distinct "
            f"{x['upload_mb']:.1f} MB v1 logs + {x['readers']} signed-in readers (fleet page, "
            f"aircraft page, flight page, trends API in turn) for {x['duration_s']:.0f} s, "
            f"local analysis pool of 1 process running; then {x['idle_s']:.0f} s idle.",
            "",
            "| figure | measured | criterion | verdict |",
            "|---|---|---|---|",
            f"| uploads | {x['uploads']} (p50 {x['upload_p50']:.1f} s, p99 "
            f"{x['upload_p99']:.1f} s) | 0 failed | {x['failed_uploads']} failed "
            f"{_v(x['failed_uploads'] == 0)} |",
            f"| reads | {x['read_n']}: {x['reads']} | 0 5xx (uploads and reads) | "
            f"{x['five_xx']} × 5xx {_v(x['five_xx'] == 0)} |",
            f"| read latency | p50 {x['read_p50']:.2f} s, p99 {x['read_p99']:.2f} s, max "
            f"{x['read_max']:.2f} s; p99 by page "
            + ", ".join(f"{k} {v:.2f} s" for k, v in x["read_p99_by_page"].items())
            + f" | p99 ≤ {READ_P99_S:g} s | {_v(x['read_p99'] <= READ_P99_S)} |",
            f"| API-process RSS | before {x['rss_before_mib']:.0f} MiB, peak under load "
            f"{x['rss_peak_load_mib']:.0f} MiB; idle start {x['rss_idle_start_mib']:.0f}, "
            f"end {x['rss_idle_end_mib']:.0f}, max {x['rss_idle_max_mib']:.0f} MiB | no growth "
            f"over {x['idle_s']:.0f} s idle (≤ {IDLE_GROWTH_MIB:g} MiB allowed) | "
            f"{growth:+.1f} MiB {_v(growth <= IDLE_GROWTH_MIB)} |",
            f"| tracebacks in the server log | {x['tracebacks']} | 0 | "
            f"{_v(x['tracebacks'] == 0)} |",
            "",
            f"Job queue at the end of the load {x['jobs_after_load']}, after the idle "
            f"{x['jobs_after_idle']} (the pool keeps analysing during the idle period)"
            + (
                f"; analysis jobs by status when the server stopped {x['job_states']['states']}"
                + (
                    "; failures: " + "; ".join(f"{n} × `{e}`" for e, n in x["job_states"]["errors"])
                    if x["job_states"]["errors"]
                    else ""
                )
                if "job_states" in x
                else ""
            )
            + ".",
        ]
        for e in x["errors"]:
            lines.append(f"  * `{e}`")
        lines.append("")
    f = r.get("flood")
    if f is not None:
        if "error" in f:
            lines.append(f"**Login flood**: the script failed: `{f['error']}`")
        else:
            ok = f["five_xx"] == 0 and f["healthz_max_s"] < HEALTHZ_S
            lines.append(
                "**Login flood** (`tests/reliability/measure_login_flood.py`, its own server on "
                f"SQLite: 80 wrong sign-ins, 40 parallel): statuses {f['codes']} in "
                f"{f['wall_s']:.1f} s; {f['five_xx']} × 5xx {_v(f['five_xx'] == 0)}; "
                f"`/healthz` max {f['healthz_max_s']:.2f} s over {f['probes']} probes "
                f"(criterion < {HEALTHZ_S:g} s) {_v(f['healthz_max_s'] < HEALTHZ_S)}; "
                f"{'both criteria met' if ok else 'criterion not met'}."
            )
    return "\n".join(lines)


def kills_text(r: dict[str, Any], meta: dict[str, Any]) -> str:
    lines = [
        "### Soak 3 — random kills during ingest (deliver 4)",
        "",
        _stamp(meta, r),
        "",
        "Each round: `navhealth serve` started on the same database and data directory, 4 "
        "uploader threads of distinct ~0.8 MB v1 logs (600 s, 20 Hz IMU), SIGKILL of the server "
        "1.5–5 s later "
        "(`orphan_grace_s` 1 s so the start-up sweep of the next start acts); a final start "
        "sweeps, then the checks.",
        "",
        "| backend | rounds | uploads sent / confirmed / cut by the kill | confirmed lost | "
        "integrity | rows without raw file / job | orphans after sweep (raw, temp) | "
        "tracebacks | median start | time |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for x in r["runs"]:
        lost = x["lost"] + x["unreadable"]
        orphans = x["orphan_raw"] + x["orphan_temp"]
        integ = x["integrity"] in ("ok", "n/a")
        lines.append(
            f"| {x['kind']} | {x['rounds']} | {x['uploads_sent']} / {x['confirmed']} / "
            f"{x['killed_in_flight']} | {x['lost']} (unreadable {x['unreadable']}) "
            f"{_v(lost == 0)} | {x['integrity']} {_v(integ)} | {x['rows_without_raw']} / "
            f"{x['rows_without_job']} {_v(x['rows_without_raw'] + x['rows_without_job'] == 0)} "
            f"| {x['orphan_raw']}, {x['orphan_temp']} {_v(orphans == 0)} | {x['tracebacks']} | "
            f"{x['start_s_median']:.1f} s | {x['seconds']:.0f} s |"
        )
    lines.append("")
    for x in r["runs"]:
        if "answers" in x:
            lines.append(
                f"* {x['kind']}: answers and transport errors of every upload sent "
                f"{x['answers']} (`ConnectError`: sent after a kill; `ReadError`, "
                "`RemoteProtocolError`, `WriteError`: cut by it)"
            )
    lines.append("")
    lines.append(
        "PostgreSQL has no `integrity_check`; there the row-level checks (every confirmed "
        "flight has its row, raw file and job) stand for it."
    )
    j = r.get("job_kills")
    if j is not None:
        lines.append("")
        if "error" in j:
            lines.append(f"**Pool-process kills**: the script failed: `{j['error']}`")
        else:
            ok = j["states"].get("succeeded", 0) == j["jobs"] and j["collateral"] == 0
            lines.append(
                "**Pool-process kills** (deliver 5, local pool; "
                f"`tests/reliability/measure_job_kills.py {j['jobs']} {j['p_kill']}`): "
                f"{j['killed']} pool processes killed under {j['jobs_hit']} jobs; states "
                f"{j['states']}; jobs charged for another's crash {j['collateral']} "
                f"{_v(ok)} (all succeed, 0 collateral); {j['seconds']:.0f} s."
            )
    return "\n".join(lines)


SECTION_TEXT = {"corpus": corpus_text, "load": load_text, "kills": kills_text}
ORDER = ("corpus", "load", "kills")


def merge(doc: str, blocks: dict[str, str], meta: dict[str, Any], total_s: float) -> str:
    """``doc`` with its generated part rewritten: ``blocks`` replace their sections, the
    other sections' blocks already there are kept."""
    old: dict[str, str] = {}
    # the markers count only on lines of their own (prose may quote them)
    found = re.search(rf"^{re.escape(BEGIN)}$(.*?)^{re.escape(END)}$", doc, re.S | re.M)
    if found:
        head, body, tail = doc[: found.start()], found.group(1), doc[found.end() :]
        for name in ORDER:
            m = re.search(rf"<!-- soak:{name} -->\n(.*?)\n<!-- /soak:{name} -->", body, re.S)
            if m:
                old[name] = m.group(1)
    else:
        marker = "## Not done (issue 16)"
        i = doc.find(marker)
        head, tail = (doc[:i], "\n\n" + doc[i:]) if i >= 0 else (doc.rstrip() + "\n\n", "\n")
    old.update(blocks)
    parts = [
        BEGIN,
        "## Soak figures (`make soak`, generated)",
        "",
        "Written by `tests/soak/run.py --write docs/reliability.md` (`make soak`); do not edit "
        "between the markers. Last write: "
        f"{meta['date']}, code {meta['rev']}, {total_s / 60:.1f} min for the sections run "
        f"({', '.join(blocks)}); backends {', '.join(meta['backends'])}.",
        "",
    ]
    for name in ORDER:
        if name in old:
            parts += [f"<!-- soak:{name} -->", old[name], f"<!-- /soak:{name} -->", ""]
    parts.append(END)
    return head.rstrip() + "\n\n" + "\n".join(parts) + "\n\n" + tail.lstrip("\n")
