"""Issue 3: consistency of filter and smoother on healthy flights (true model = filter model)."""

from __future__ import annotations

import numpy as np
from common import Check, Context, Section, pyplot, rms, savefig, table
from scipy.stats import chi2

NAME = "consistency"
TITLE = "Issue 3 — consistency on healthy 30-min flights"
SEED0 = 11000
GAMMA2 = 1.0 + 3.0 * np.sqrt(2.0)
SKIP = 100  # first 10 s: initial transient


def plan(quick: bool) -> dict:
    n, T = (2, 600.0) if quick else (20, 1800.0)
    return {"flights": n, "flight_s": T, "cpu_s": n * T / 3600 * 3.5}


def flight(seed: int, T: float) -> dict:
    from navhealth.estimation import FilterOptions, run_forward, smooth
    from navhealth.estimation.consistency import nees, true_state
    from navhealth.sensor_model import default_model
    from navhealth.simulation import simulate_flight

    model = default_model()
    log = simulate_flight(duration_s=T, seed=seed, true_model=model, with_truth=True)
    rec = run_forward(log, model, FilterOptions(keep_covariance=True))
    sm = smooth(rec)
    X = true_state(rec.nav, rec.est, log.truth, rec.k)
    ne = nees(X[SKIP:], rec.U_post[SKIP:], rec.d_post[SKIP:])
    e_s = X + sm.d[:, :15]
    sig = np.sqrt(sm.P_smooth_diag[:, :15])
    inside = np.abs(e_s[SKIP:-1]) <= 3.0 * sig[SKIP:-1] + 1e-15
    beta = rec.beta[:, :6]
    ok = np.isfinite(beta)
    return {
        "nees": ne.astype(np.float32),
        "beta_mean": np.nanmean(beta, axis=0),
        "beta_exceed": np.array([np.mean(beta[ok[:, j], j] > GAMMA2) for j in range(6)]),
        "cover_state": inside.mean(axis=0),
        "cover_epoch": float(np.mean(inside.all(axis=1))),
        "rms_f": rms(X[SKIP:]),
        "rms_s": rms(e_s[SKIP:]),
        "P_s_mean": np.mean(sm.P_smooth_diag[SKIP:, 9:15], axis=0),
    }


def run(ctx: Context) -> Section:
    from navhealth.estimation import CHANNELS
    from navhealth.sensor_model import SENSORS, default_model

    p = plan(ctx.quick)
    n, T = p["flights"], p["flight_s"]
    res = ctx.map(flight, [(SEED0 + i, T) for i in range(n)], "consistency")
    E = min(len(r["nees"]) for r in res)
    NE = np.stack([r["nees"][:E] for r in res]).astype(float)  # (flights, epochs)
    per_flight = NE.mean(axis=1)
    ens = NE.mean(axis=0)  # ensemble average per epoch: n * ens ~ chi2(15 n)
    lo, hi = chi2.ppf([0.025, 0.975], 15 * n) / n
    avg = float(ens.mean())
    frac_in = float(np.mean((ens >= lo) & (ens <= hi)))
    bm = np.stack([r["beta_mean"] for r in res])
    bx = np.stack([r["beta_exceed"] for r in res])
    chan_mean, chan_exc = bm.mean(axis=0), bx.mean(axis=0)
    cov_state = np.stack([r["cover_state"] for r in res])
    cov_epoch = np.array([r["cover_epoch"] for r in res])
    rf = np.stack([r["rms_f"] for r in res])
    rs = np.stack([r["rms_s"] for r in res])
    ratio = rs / rf
    prior = np.array([default_model().axis(s).bias_sigma for s in SENSORS])
    Ps = np.stack([r["P_s_mean"] for r in res]).mean(axis=0)
    observed = Ps < 0.25 * prior**2  # ALGORITHMS 6.2 step 1: observable when P_kk|E <= 0.25 s^2
    weak = (Ps >= 0.25 * prior**2) & (Ps < 0.5 * prior**2)

    checks = [
        Check(f"average NEES of the 15 base states inside its two-sided 95 % chi2 band "
              f"[{lo:.2f}, {hi:.2f}]", bool(lo <= avg <= hi),
              f"{avg:.2f} (per-epoch ensemble mean inside the band at {100 * frac_in:.1f} % of "
              f"epochs)"),
        Check("every channel's mean beta in [0.85, 1.2]",
              bool(np.all((chan_mean >= 0.85) & (chan_mean <= 1.2))),
              f"{chan_mean.min():.3f} … {chan_mean.max():.3f}"),
        Check("every channel's exceedance fraction of gamma^2 = 1+3*sqrt(2) in [0.01, 0.04]",
              bool(np.all((chan_exc >= 0.01) & (chan_exc <= 0.04))),
              f"{chan_exc.min():.4f} … {chan_exc.max():.4f}"),
        Check("truth within the smoother's +-3 sigma at >= 99 % of epochs (each state)",
              bool(cov_state.mean(axis=0).min() >= 0.99),
              f"worst state {100 * cov_state.mean(axis=0).min():.2f} %, worst flight-state "
              f"{100 * cov_state.min():.2f} %, all 15 at once {100 * cov_epoch.mean():.2f} %"),
        Check("smoothed position and velocity RMS <= 0.8 x filtered, on every flight",
              bool(np.all(ratio[:, 0:6] <= 0.8)),
              f"max ratio position {ratio[:, 0:3].max():.3f}, velocity {ratio[:, 3:6].max():.3f}"),
        Check("each well-observed Gauss-Markov state's smoothed RMS below its filtered one",
              bool(np.all(ratio[:, 9:15][:, observed] < 1.0)),
              f"well observed (mean P_kk|E < 0.25 sigma^2): "
              f"{', '.join(s for s, o in zip(SENSORS, observed, strict=True) if o)}; max ratio "
              f"{ratio[:, 9:15][:, observed].max() if observed.any() else float('nan'):.3f}; "
              f"weakly observed (0.25-0.5 sigma^2): "
              + ", ".join(f"{s} max ratio {ratio[:, 9 + i].max():.3f} (flights with ratio > 1: "
                          f"{int(np.sum(ratio[:, 9 + i] >= 1))}/{n})"
                          for i, s in enumerate(SENSORS) if weak[i])),
    ]  # fmt: skip
    names = ["dr_n", "dr_e", "dr_d", "dv_n", "dv_e", "dv_d", "phi_n", "phi_e", "phi_d",
             *SENSORS]  # fmt: skip
    body = [
        "Time correlation: the NEES of one flight is strongly autocorrelated in time, so epochs "
        "are not averaged as if independent. At each epoch the NEES is averaged over the "
        f"{n} flights (n·NEES̄ ~ chi2(15n) per epoch, Bar-Shalom's ensemble test); the band is "
        "that per-epoch band, the reported figure its time average, and the fraction of epochs "
        "inside the band is given beside it (nominal 95 %).",
        "",
        table(["quantity", "value"], [
            ("flights x length", f"{n} x {T:.0f} s"),
            ("time-averaged ensemble NEES (15 states)", avg),
            ("95 % band per epoch", f"[{lo:.2f}, {hi:.2f}]"),
            ("epochs with ensemble NEES inside the band", f"{100 * frac_in:.1f} %"),
            ("per-flight mean NEES: min / median / max",
             f"{per_flight.min():.2f} / {np.median(per_flight):.2f} / {per_flight.max():.2f}"),
        ]),  # fmt: skip
        "",
        "Channel statistics (mean over flights):",
        "",
        table(["channel", "mean beta", "exceedance of gamma^2", "min/max over flights (beta)"],
              [(c, chan_mean[j], chan_exc[j], f"{bm[:, j].min():.3f} / {bm[:, j].max():.3f}")
               for j, c in enumerate(CHANNELS[:6])]),  # fmt: skip
        "",
        "Filtered vs smoothed error RMS (mean over flights) and smoother 3-sigma coverage:",
        "",
        table(["state", "filtered RMS", "smoothed RMS", "ratio (max over flights)",
               "3-sigma coverage", "mean P_kk/E / sigma^2"],
              [(nm, rf[:, i].mean(), rs[:, i].mean(), ratio[:, i].max(),
                f"{100 * cov_state[:, i].mean():.2f} %",
                Ps[i - 9] / prior[i - 9] ** 2 if i >= 9 else None)
               for i, nm in enumerate(names)]),
    ]  # fmt: skip
    plt = pyplot()
    if plt is not None:
        fig, ax = plt.subplots(1, 2, figsize=(9, 3.2))
        tt = (np.arange(E) + SKIP) * 0.1
        ax[0].plot(tt, ens, lw=0.6)
        ax[0].axhline(lo, color="r", ls="--", lw=0.8)
        ax[0].axhline(hi, color="r", ls="--", lw=0.8)
        ax[0].set(xlabel="t [s]", ylabel="ensemble NEES", title=f"NEES, mean of {n} flights")
        ax[1].hist(NE[:, ::50].ravel(), bins=60, density=True, alpha=0.7)
        x = np.linspace(0, 50, 200)
        ax[1].plot(x, chi2.pdf(x, 15), "r")
        ax[1].set(xlabel="NEES (every 5 s)", title="NEES vs chi2(15)")
        fig.tight_layout()
        body += ["", savefig(fig, ctx, "consistency_nees")]
    return Section(NAME, TITLE, "\n".join(body), checks,
                   seeds=f"{SEED0}–{SEED0 + n - 1}", flight_hours=n * T / 3600)  # fmt: skip
