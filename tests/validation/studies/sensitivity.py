"""Issue 4: localization probability and delay vs step size and ramp rate."""

from __future__ import annotations

import numpy as np
from common import Check, Context, Section, cycle_flight, pyplot, savefig, table

NAME = "sensitivity"
TITLE = "Issue 4 — sensitivity: localization vs step size and ramp rate"
SEED0 = 15000
T = 1200.0
ONSET = 400.0
AXES = {"accel": ("accel_x", "accel_y", "accel_z"), "gyro": ("gyro_x", "gyro_y", "gyro_z")}
STEPS = (2, 5, 10, 20)  # sigma
RAMPS = (0.005, 0.02, 0.1)  # sigma per second
IMU = (*AXES["accel"], *AXES["gyro"])


def _cases(quick: bool) -> list[tuple[str, str, float, int]]:
    seeds = 1 if quick else 3
    steps = (20,) if quick else STEPS
    ramps = () if quick else RAMPS
    axes = ("accel_x", "gyro_z") if quick else IMU
    out = []
    for ax in axes:
        for kind, mags in (("step", steps), ("ramp", ramps)):
            for m in mags:
                out += [(ax, kind, m, s) for s in range(seeds)]
    return out


def plan(quick: bool) -> dict:
    n = len(_cases(quick))
    return {"flights": n, "flight_s": T, "cpu_s": n * T / 3600 * 3.3}


def _job(ax: str, kind: str, mag: float, rep: int, seed: int) -> dict:
    r = cycle_flight(seed, T, (f"{ax}:{kind}:{ONSET:g}:{mag:g}sigma",))
    st = r["states"]
    failed = [k for k in IMU if st[k] == "failed"]
    first, onset = r["first"][ax], r["onset"][ax]
    return {
        "ax": ax, "kind": kind, "mag": mag,
        "localized": st[ax] == "failed" and failed == [ax],
        "detected": st[ax] != "serviceable",
        "wrong": [k for k in failed if k != ax],
        "delay": first - ONSET if st[ax] == "failed" and first is not None else None,
        "onset_err": onset - ONSET if st[ax] == "failed" and onset is not None else None,
        "causal": st[ax] == "failed" and r["causal"][ax],
        "ambiguous": bool(r["ambiguous"].get(ax)),
    }  # fmt: skip


def run(ctx: Context) -> Section:
    cases = _cases(ctx.quick)
    args = [(*c, SEED0 + i) for i, c in enumerate(cases)]
    res = ctx.map(_job, args, "sensitivity")
    rows, curves = [], {}
    for kind, mags in (("step", STEPS), ("ramp", RAMPS)):
        for typ, axes in AXES.items():
            for m in mags:
                cell = [r for r in res if r["kind"] == kind and r["mag"] == m and r["ax"] in axes]
                if not cell:
                    continue
                loc = np.mean([r["localized"] for r in cell])
                det = np.mean([r["detected"] for r in cell])
                d = [r["delay"] for r in cell if r["delay"] is not None]
                e = [r["onset_err"] for r in cell if r["onset_err"] is not None]
                causal = sum(r["causal"] for r in cell)
                wrong = sorted({w for r in cell for w in r["wrong"]})
                per_axis = {a: sum(r["localized"] for r in cell if r["ax"] == a) for a in axes}
                unit = "sigma" if kind == "step" else "sigma/s"
                rows.append((kind, typ, f"{m:g} {unit}", len(cell), f"{100 * loc:.0f} %",
                             f"{100 * det:.0f} %",
                             f"{causal}/{len(d)}" if d else "–",
                             float(min(d)) if d else None,
                             float(np.median(d)) if d else None, float(max(d)) if d else None,
                             float(np.median(e)) if e else None,
                             float(max(e, key=abs)) if e else None,
                             " ".join(f"{a[-1]}:{v}" for a, v in per_axis.items()),
                             ", ".join(wrong) or "none"))  # fmt: skip
                curves.setdefault((kind, typ), []).append((m, loc, np.median(d) if d else np.nan))
    big = [r for r in res if r["kind"] == "step" and r["mag"] == 20]
    checks = [
        Check("(table required by the issue; no numeric bound) — sanity: 20 sigma steps "
              "localized on every axis", all(r["localized"] for r in big),
              f"{sum(r['localized'] for r in big)}/{len(big)} flights"),
    ]  # fmt: skip
    body = [
        f"20-min flights ({T:.0f} s), fault from {ONSET:.0f} s to the end, `mid-grade` truth and "
        "filter model; each cell pools the three axes of the triad × "
        f"{1 if ctx.quick else 3} seeds. *Localized*: the faulty axis is `failed` and no other "
        "IMU axis is; *detected*: the faulty axis is not serviceable; delay = first violation "
        "− fault start (flights where the faulty axis is `failed`), the first violation being "
        "the earliest causal alarm attributed to the axis (its correction CUSUM, its running "
        "estimate leaving the prior envelope, or a forward channel), or its backward F_S "
        "crossing when there is none (*causally dated*: flights with a causal alarm, of those "
        "with a delay; a negative delay is a date before the fault); "
        "onset error = onset estimate − fault start (the change point behind "
        "that alarm; it may precede the first violation; largest = the one of largest "
        "magnitude, with its sign). Ramp magnitudes are in model sigma per second "
        "(after 800 s: 4, 16, 80 sigma).",
        "",
        table(["kind", "sensors", "size", "flights", "localized", "detected",
               "causally dated", "min delay [s]", "median delay [s]", "max delay [s]",
               "median onset error [s]",
               "largest onset error [s]", "localized per axis",
               "other axes failed"], rows),
    ]  # fmt: skip
    plt = pyplot()
    if plt is not None and not ctx.quick:
        fig, ax = plt.subplots(1, 2, figsize=(9, 3.2))
        for (kind, typ), c in curves.items():
            if kind != "step":
                continue
            m, loc, d = np.array(c).T
            ax[0].plot(m, 100 * loc, "o-", label=typ)
            ax[1].plot(m, d, "o-", label=typ)
        ax[0].set(xscale="log", xlabel="step [sigma]", ylabel="localized [%]")
        ax[1].set(xscale="log", xlabel="step [sigma]", ylabel="median delay [s]")
        ax[0].legend()
        fig.tight_layout()
        body += ["", savefig(fig, ctx, "sensitivity_steps")]
    return Section(NAME, TITLE, "\n".join(body), checks,
                   seeds=f"{SEED0}–{SEED0 + len(args) - 1}",
                   flight_hours=len(args) * T / 3600)  # fmt: skip
