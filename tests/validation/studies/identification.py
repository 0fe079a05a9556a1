"""Issue 4: identification of gyro-x tau, the paper's case (true 1000 s, prior 300 s)."""

from __future__ import annotations

import math

import numpy as np
from common import Check, Context, Section, pyplot, savefig, table

NAME = "identification"
TITLE = "Issue 4 — identification, the paper's case (gyro x: true tau 1000 s, prior 300 s)"
SEED0 = 17000
TAU_TRUE, TAU_PRIOR = 1000.0, 300.0
SIGMAS = {"mid-grade": None, "0.5 deg/h": 2.42e-6}
SENSORS = ("accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z")
OBS = 0.5  # the cycle's OBSERVABLE_RATIO
METHODS = ("cycle", "full", "prior_tau", "truth")
CHECKED = ("cycle",)  # per flight: the report's identification
POOLED = "likelihood"  # pooled and tuned: `navhealth identify`'s default method
LAG_CHECK_S = (0.0, 30.0, 60.0, 120.0, 240.0, 360.0)  # lags of the R_e consistency table


def _counts(quick: bool) -> tuple[int, int, int, float]:
    """(flights per case, flights pooled, flights re-run with the tuned model, length)."""
    return (3, 3, 1, 3600.0) if quick else (40, 30, 10, 3600.0)


def plan(quick: bool) -> dict:
    n, n_pool, n_re, T = _counts(quick)
    cases = 1 if quick else len(SIGMAS)
    k = cases * (n + 2 * n_re + 2 * n_pool)
    lik = cases * n_pool * 31 * 0.6  # 31 filter runs per pooled flight for the likelihood
    return {"flights": k, "flight_s": T, "cpu_s": k * T / 3600 * 4.5 + lik + (0 if quick else 60)}


def models(sigma: float | None) -> tuple[dict, dict]:
    from navhealth.sensor_model import preset

    true, prior = preset("mid-grade"), preset("mid-grade")
    true.gyro.x.tau_s = TAU_TRUE
    if sigma is not None:
        true.gyro.x.bias_sigma = prior.gyro.x.bias_sigma = sigma
    return true.to_dict(), prior.to_dict()


def _job(seed: int, T: float, sigma: float | None) -> dict:
    """One flight: the cycle's identification, the tail fit, and the estimator on the truth."""
    from navhealth.cycle import analyze_flight
    from navhealth.identification import identify
    from navhealth.sensor_model import parse_model
    from navhealth.simulation import simulate_flight

    tm, pm = (parse_model(m) for m in models(sigma))
    log = simulate_flight(duration_s=T, seed=seed, true_model=tm, with_truth=True)
    rep = analyze_flight(log, pm)
    js = rep.to_json()
    rec, sm = rep.record, rep.smoothed
    dt = float(np.median(np.diff(rec.t)))
    out = {m: {} for m in METHODS}
    out.update(seed=seed, acf={})
    for s, name in enumerate(SENSORS):
        ax = pm.axis(name)
        e = js["sensors"][name]
        out["cycle"][name] = e.get("identified")
        out["acf"][("cycle", name)] = e.get("acf")
        P = sm.P_smooth_diag[:, 9 + s]
        mask = P <= OBS * ax.bias_sigma**2
        if e["state"] == "failed" and e.get("onset_s") is not None:
            mask &= rec.t < e["onset_s"]
        boot = 200 if name == "gyro_x" else 0
        it, acf = identify(sm.est[:, s], dt, tau_prior_s=ax.tau_s, mask=mask, smoothing_var=P,
                           bootstrap=boot, seed=seed, smoothing_error_tau_s=ax.tau_s)  # fmt: skip
        out["prior_tau"][name] = it.to_json()
        out["acf"][("prior_tau", name)] = acf.to_json()
        r_e = sm.error_lags.acf(s, mask)
        it, acf = identify(sm.est[:, s], dt, tau_prior_s=ax.tau_s, mask=mask, smoothing_var=P,
                           bootstrap=boot, seed=seed, smoothing_acf=r_e)  # fmt: skip
        out["full"][name] = it.to_json()
        out["acf"][("full", name)] = acf.to_json()
        truth = (log.truth.accel_err if s < 3 else log.truth.gyro_err)[rec.k, s % 3]
        out.setdefault("lagcheck", {})[name] = _lag_check(truth - sm.est[:, s], sm, s, dt)
        it, acf = identify(truth, dt, tau_prior_s=ax.tau_s, bootstrap=boot, seed=seed)
        out["truth"][name] = it.to_json()
        out["acf"][("truth", name)] = acf.to_json()
    out["beta"] = _beta_stats(js, sm)
    return out


def _lag_check(err: np.ndarray, sm, s: int, dt: float) -> dict:
    """Sums of the actual smoothing error's lag products and of the smoother's prediction.

    At the lags ``LAG_CHECK_S``, over the smoother's own start epochs (all epochs usable):
    sum over starts of e_{j-m} e_j and of the predicted Cov(e_{j-m}, e_j), and their count;
    summed over flights, their ratio is a Monte-Carlo check of the lag covariance.
    """
    el = sm.error_lags
    j = np.arange(el.cov.shape[0]) * el.stride
    out = {}
    pred = el.acf(s)  # dense over lags 0..L
    for lag_s in LAG_CHECK_S:
        m = int(round(lag_s / dt))
        if m >= pred.size:
            continue
        ok = j - m >= 0
        emp = float(np.sum(err[j[ok] - m] * err[j[ok]]))
        # the mean prediction over the same starts (the dense curve is already that mean)
        out[lag_s] = (emp, float(pred[m]) * int(ok.sum()), int(ok.sum()))
    return out


def _beta_stats(js: dict, sm) -> dict:
    ch = js["channels"]
    return {
        "beta_mean": {c: v["beta_mean"] for c, v in ch.items()},
        "exceed": {c: v["beta_exceed_fraction"] for c, v in ch.items()},
        "beta_s_gx": float(np.nanmean(sm.beta_s[:, 12])),
        "F_S_gx": js["sensors"]["gyro_x"]["F_S_max"],
    }


def _curves(
    seed: int, T: float, sigma: float | None, extra: dict | None = None, taus: dict | None = None
) -> dict:
    """One flight's innovation log-likelihood curves over each sensor's tau, as
    ``navhealth identify`` computes them (`identification.refilter.flight_tau_likelihoods`:
    the prior model re-filtered with each sensor's tau on the grid of 0.25x..8x the prior, or
    at the refinement points ``extra``), with the prior's tau replaced by ``taus``."""
    from navhealth.identification.refilter import flight_tau_likelihoods
    from navhealth.sensor_model import parse_model
    from navhealth.simulation import simulate_flight

    tm, pm = (parse_model(m) for m in models(sigma))
    pm = pm.with_taus(taus or {})
    log = simulate_flight(duration_s=T, seed=seed, true_model=tm)
    return {s: c.to_json() for s, c in flight_tau_likelihoods(log, pm, taus=extra).items()}


def _rerun(seed: int, T: float, sigma: float | None, model: dict) -> dict:
    from navhealth.cycle import analyze_flight
    from navhealth.sensor_model import parse_model
    from navhealth.simulation import simulate_flight

    tm = parse_model(models(sigma)[0])
    log = simulate_flight(duration_s=T, seed=seed, true_model=tm)
    rep = analyze_flight(log, parse_model(model))
    return _beta_stats(rep.to_json(), rep.smoothed)


def _covers(ident: dict | None, tau: float) -> bool:
    if not ident or not ident.get("tau_ci_s"):
        return False
    lo, hi = ident["tau_ci_s"]
    return lo <= tau and (hi is None or tau <= hi)


def _fmt_ci(ident) -> str:
    if ident is None or ident.tau_ci_s is None:
        return "–"
    lo, hi = ident.tau_ci_s
    return f"[{lo:.0f}, {'∞' if hi is None else f'{hi:.0f}'}]"


def _case(ctx: Context, label: str, sigma: float | None, seed0: int) -> tuple[list, str, dict]:
    from navhealth.cycle import TAIL_SKIP_FRAC
    from navhealth.identification import AcfEstimate, pool, tune_model
    from navhealth.sensor_model import parse_model

    n, n_pool, n_re, T = _counts(ctx.quick)
    res = ctx.map(_job, [(seed0 + i, T, sigma) for i in range(n)], f"identification {label}")
    prior = parse_model(models(sigma)[1])
    checks, lines, fig = [], [], {}
    # per flight, gyro x
    rows = []
    for meth in METHODS:
        ids = [r[meth]["gyro_x"] for r in res]
        taus = np.array([i["tau_s"] if i else np.nan for i in ids], float)
        cov = sum(_covers(i, TAU_TRUE) for i in ids)
        unb = sum(bool(i and i.get("tau_ci_s") and i["tau_ci_s"][1] is None) for i in ids)
        fig[meth] = taus
        rows.append((meth, f"{cov}/{n}", int(np.sum(np.isnan(taus))), float(np.nanmedian(taus)),
                     f"[{np.nanquantile(taus, 0.16):.0f}, {np.nanquantile(taus, 0.84):.0f}]",
                     unb))  # fmt: skip
    need = math.ceil(34 * n / 40)
    for meth in CHECKED:
        cov = sum(_covers(r[meth]["gyro_x"], TAU_TRUE) for r in res)
        checks.append(
            Check(
                f"[{label}] per flight the 95 % interval covers the truth in >= 34 "
                f"of 40 one-hour flights ({meth})",
                cov >= need,
                f"{cov}/{n}",
            )
        )
    lines += [
        f"**{label}** (gyro x sigma = {prior.gyro.x.bias_sigma:.3g} rad/s in truth and prior). "
        f"Per flight, gyro x ({n} flights of {T:.0f} s): *cycle* = the report's `identified` "
        "(`cycle.identify_sensors`: the ACF of the smoothed estimate plus the smoother's own "
        "lag covariance of its error, R_x(m) = R_xhat(m) + R_e(m), ALGORITHMS 6.2 step 7); "
        f"the fit leaves out lags below {TAIL_SKIP_FRAC} tau_prior and fits the amplitude freely "
        "(`cycle.TAIL_SKIP_FRAC`); *full* = the same corrected ACF fitted from lag 0 with "
        "sigma^2 = R_0; "
        "*prior_tau* = the earlier approximation R_e(m) = mean P_kk|E exp(-t/tau_prior), full "
        "fit; *truth* = the same "
        "estimator on the true Gauss-Markov error at the filter epochs (what the estimator can "
        "do on the process itself).",
        "",
        table(["input", "interval covers 1000 s", "not identified", "median tau [s]",
               "16–84 % tau [s]", "upper end unbounded"], rows),
        "",
    ]  # fmt: skip
    # pooled over n_pool flights, all sensors
    pooled: dict = {}
    prow = []
    for meth in METHODS:
        for s in SENSORS:
            acfs = [AcfEstimate.from_json(r["acf"][(meth, s)]) for r in res[:n_pool]
                    if r["acf"].get((meth, s))]  # fmt: skip
            tau_p = prior.axis(s).tau_s
            skip = 0.0  # each record carries its own fit setting
            te = tau_p if meth == "prior_tau" else None
            idn = None
            if acfs:
                idn = pool(acfs, tau_prior_s=tau_p, seed=1, skip_lags_s=skip,
                           smoothing_error_tau_s=te)  # fmt: skip
            pooled[(meth, s)] = idn
            true_tau = TAU_TRUE if s == "gyro_x" else TAU_PRIOR
            if idn is None or idn.tau_s is None:
                prow.append((meth, s, true_tau, None, "–", None, None, idn and idn.reason))
                continue
            prow.append((meth, s, true_tau, idn.tau_s, _fmt_ci(idn),
                         idn.tau_s / true_tau - 1.0,
                         (idn.alpha_sd or 0) / idn.alpha if idn.alpha else None,
                         idn.quality))  # fmt: skip
    # pooled by the innovation likelihood over each sensor's tau (navhealth identify)
    from navhealth.identification import (
        TauLikelihood,
        identify_from_likelihood,
        tune_by_likelihood,
    )

    passes = []
    prior_taus = {s: prior.axis(s).tau_s for s in SENSORS}

    def evaluate(taus, extra):  # noqa: ANN001, ANN202 - one pass over the pooled flights
        ex = None if extra is None else {s: [float(v) for v in t] for s, t in extra.items()}
        changed = {s: t for s, t in taus.items() if t != prior_taus[s]}
        passes.append((changed, sorted(ex or {})))
        out = ctx.map(_curves, [(seed0 + i, T, sigma, ex, changed) for i in range(n_pool)],
                      f"likelihood {label}" + ("" if ex is None else " (refinement)"))  # fmt: skip
        return [{s: TauLikelihood.from_json(c) for s, c in o.items()} for o in out]

    sigmas = {s: prior.axis(s).bias_sigma for s in SENSORS}
    lik, _, order, curves = tune_by_likelihood(evaluate, prior_taus, sigmas)
    # the same curves one flight at a time: is the reported interval honest?
    per = [identify_from_likelihood(c["gyro_x"]) for c in curves]
    per_ok = [i for i in per if i.identified]
    per_cov = sum(_covers(i.to_json(), TAU_TRUE) for i in per_ok)
    for s in SENSORS:
        idn = pooled[(POOLED, s)] = lik[s]
        true_tau = TAU_TRUE if s == "gyro_x" else TAU_PRIOR
        if idn.tau_s is None:
            prow.append((POOLED, s, true_tau, None, "–", None, None, idn.reason))
            continue
        prow.append((POOLED, s, true_tau, idn.tau_s, _fmt_ci(idn), idn.tau_s / true_tau - 1.0,
                     idn.alpha_sd / idn.alpha, idn.quality))  # fmt: skip
    T_pool = n_pool * T
    bound = math.sqrt(2 * TAU_TRUE / T_pool)
    lines += [
        f"Pooled over {n_pool} flights ({T_pool / 3600:.0f} flight-hours; sqrt(2 tau/T) = "
        f"{bound:.3f} for tau = 1000 s, {math.sqrt(2 * TAU_PRIOR / T_pool):.3f} for 300 s):",
        "",
        table(["input", "sensor", "true tau [s]", "pooled tau [s]", "95 % interval [s]",
               "tau/true - 1", "reported rel. sd(alpha)", "quality / reason"], prow),
        "",
        "*likelihood* = `navhealth identify`'s default: each flight re-filtered with the "
        "sensor's tau at 0.25, 0.5, 1, 2, 4, 8 x the prior (the rest of the model, sigma "
        "included, held; prior inflation off; every innovation at full weight, only gross "
        "glitches beyond 5.3 sigma rejected: the model's exact filter, not the analysis' "
        "Huber weighting), the innovation log-likelihoods summed over "
        "the flights, a cubic spline in ln tau, the maximum and the 95 % interval where the "
        "pooled curve is within 1.92 of it (Wilks), widened at both ends for an approximation "
        "floor of 0.1 in sd(ln tau) added in quadrature (`likelihood.MODEL_SD_LN_TAU`, sized "
        "on these seeds under the earlier Huber-weighted re-filter, where 30 h without it put "
        "the correctly modelled accel y at 257–261 s, [240, 283] and [234, 283]; not re-sized "
        "since); "
        "sd(alpha) from the curvature and the floor. The ACF rows "
        "pool the per-flight ACF records (`identification.pool`). Passes over the pooled "
        "flights (`tune_by_likelihood`: adopt the most significant tau, re-identify the "
        "others under it): "
        + "; ".join(
            ("grid" if not ex else "refinement of " + ", ".join(ex))
            + (" with " + ", ".join(f"{k} = {v:.0f} s" for k, v in ch.items()) if ch else "")
            for ch, ex in passes
        )
        + f". Adopted in order: {', '.join(order) or 'none'}.",
        "",
        f"The likelihood one flight at a time (gyro x): identified in {len(per_ok)}/{n_pool} "
        f"flights (the others' curves are flat or still rising at a grid end), and the 95 % "
        f"interval of those covers 1000 s in {per_cov}/{len(per_ok)}.",
        "",
    ]  # fmt: skip
    # Monte-Carlo check of the smoother's error lag covariance against the actual errors
    lrow, worst = [], 0.0
    for name in SENSORS:
        cells = []
        p0 = None
        for lag_s in LAG_CHECK_S:
            got = [r["lagcheck"][name][lag_s] for r in res if lag_s in r["lagcheck"][name]]
            if not got:
                cells.append("–")
                continue
            emp, pred, cnt = (sum(g[i] for g in got) for i in range(3))
            emp, pred = emp / cnt, pred / cnt
            if lag_s == 0.0:
                p0 = pred
            cells.append(f"{emp / p0:.3f} / {pred / p0:.3f}")
            if name != "gyro_x":
                worst = max(worst, abs(emp - pred) / p0)
        lrow.append((name, f"{p0:.3g}", *cells))
    checks.append(Check(f"[{label}] the smoother's predicted smoothing-error lag covariance "
                        "matches the actual errors' (Monte Carlo over the flights; correctly "
                        "modelled axes): |empirical - predicted| <= 0.2 x predicted variance "
                        "at every tabulated lag", worst <= 0.2,
                        f"worst {worst:.3f} x predicted variance"))  # fmt: skip
    lines += [
        f"Smoothing-error lag covariance, empirical / predicted, both over the predicted lag-0 "
        f"variance (mean over the smoother's start epochs of {n} flights; the empirical one "
        "from the true errors; gyro x is mis-modelled, so its prediction is the model's):",
        "",
        table(["sensor", "predicted variance", *[f"lag {v:.0f} s" for v in LAG_CHECK_S]],
              lrow),
        "",
    ]  # fmt: skip
    for meth in (POOLED,):
        g = pooled[(meth, "gyro_x")]
        rel = None if g is None or g.tau_s is None else g.tau_s / TAU_TRUE - 1
        got = (
            "not identified"
            if rel is None
            else f"{g.tau_s:.0f} s ({100 * rel:+.0f} %), interval {_fmt_ci(g)}"
        )
        checks.append(Check(f"[{label}] pooled over 30 flight-hours tau within +-35 % of 1000 s "
                            f"({meth})", rel is not None and abs(rel) <= 0.35, got))  # fmt: skip
    # tuning with the proposed (tail) pooled identification
    from navhealth.identification import accept

    idents = {s: pooled[(POOLED, s)] for s in SENSORS if pooled[(POOLED, s)] is not None}
    # as navhealth identify --method likelihood: sigma is held, only tau can be adopted
    tuned, dec = tune_model(prior, idents, flights=[f"SIM-{seed0 + i}" for i in range(n_pool)],
                            adopt_sigma=False)  # fmt: skip
    others_ok = []
    for s in SENSORS:
        if s == "gyro_x":
            continue
        for meth in (POOLED,):
            idn = pooled[(meth, s)]
            if idn is None:
                others_ok.append((meth, s, True, "no estimate"))
                continue
            adopted, why = accept(idn, tau_prior_s=TAU_PRIOR)
            cov = (
                idn.tau_ci_s is not None
                and idn.tau_ci_s[0] <= TAU_PRIOR
                and (idn.tau_ci_s[1] is None or TAU_PRIOR <= idn.tau_ci_s[1])
            )
            others_ok.append((meth, s, (not adopted) or cov, why))
    for meth in (POOLED,):
        bad = [f"{s} ({w})" for m, s, ok, w in others_ok if m == meth and not ok]
        checks.append(Check(f"[{label}] every other axis (true = model = 300 s) either not "
                            f"adopted or its pooled interval covers 300 s ({meth})", not bad,
                            "; ".join(bad) or "all five axes"))  # fmt: skip
    lines += [
        f"Tuning (`tune_model`, k_sd = 2, sigma held) from the pooled *{POOLED}* "
        "identifications: "
        + ", ".join(
            f"{s}: {'adopted' if e['adopted'] else 'kept'} (tau {tuned.axis(s).tau_s:.0f} s)"
            for s, e in dec.items()
        ),
        "",
    ]
    gc = TauLikelihood.from_json(lik["gyro_x"].likelihood)  # pooled, refinement nodes included
    lines += [
        f"The pooled likelihood curve of gyro x ({n_pool} flights), drop from its largest "
        "grid value:",
        "",
        table(["tau [s]", *[f"{v:.0f}" for v in gc.taus_s]],
              [("log-likelihood - max", *[f"{v:.2f}" for v in gc.loglik - gc.loglik.max()])]),
        "",
    ]  # fmt: skip
    # re-run with the tuned model vs the prior model, same seeds
    re_seeds = [seed0 + n + 100 + i for i in range(n_re)]
    tdict = tuned.to_dict()
    pdict = prior.to_dict()
    runs = ctx.map(_rerun, [(sd, T, sigma, m) for m in (pdict, tdict) for sd in re_seeds],
                   f"re-run {label}")  # fmt: skip
    before, after = runs[:n_re], runs[n_re:]

    def agg(rs, key, sub=None):
        v = [r[key] if sub is None else r[key][sub] for r in rs]
        return float(np.mean([x for x in v if x is not None]))

    chans = sorted(before[0]["beta_mean"])
    brow = [(c, agg(before, "beta_mean", c), agg(after, "beta_mean", c),
             agg(before, "exceed", c), agg(after, "exceed", c)) for c in chans]  # fmt: skip
    brow.append(("gyro_x beta_S (backward)", agg(before, "beta_s_gx"), agg(after, "beta_s_gx"),
                 None, None))  # fmt: skip
    brow.append(("gyro_x max F_S", agg(before, "F_S_gx"), agg(after, "F_S_gx"), None, None))
    d_before = sum(abs(agg(before, "beta_mean", c) - 1) for c in chans)
    d_after = sum(abs(agg(after, "beta_mean", c) - 1) for c in chans)
    gx_b, gx_a = abs(agg(before, "beta_s_gx") - 1), abs(agg(after, "beta_s_gx") - 1)
    n_adopted = sum(bool(e["adopted"]) for e in dec.values())
    # with nothing adopted the re-run repeats the prior model: nothing to show, not a pass
    checks.append(Check(f"[{label}] after tuning, re-running with the tuned model brings the "
                        "beta statistics closer to nominal",
                        n_adopted > 0 and d_after <= d_before and gx_a <= gx_b,
                        f"{n_adopted} axes adopted; sum |mean beta - 1| over channels "
                        f"{d_before:.4f} -> {d_after:.4f}; "
                        f"gyro_x |mean beta_S - 1| {gx_b:.3f} -> {gx_a:.3f}"))  # fmt: skip
    lines += [
        f"Beta statistics on {n_re} fresh flights (seeds {re_seeds[0]}–{re_seeds[-1]}) flown with "
        "the prior model and with the tuned model:",
        "",
        table(["statistic", "mean beta, prior model", "mean beta, tuned model",
               "exceedance, prior", "exceedance, tuned"], brow),
        "",
    ]  # fmt: skip
    return checks, "\n".join(lines), fig


def run(ctx: Context) -> Section:
    from navhealth.identification import validate_identification

    checks, parts, figs = [], [], {}
    cases = list(SIGMAS.items())[:1] if ctx.quick else list(SIGMAS.items())
    for i, (label, sigma) in enumerate(cases):
        c, text, fig = _case(ctx, label, sigma, SEED0 + 1000 * i)
        checks += c
        parts.append(text)
        figs[label] = fig
    if not ctx.quick:  # the estimator alone on exact Gauss-Markov records
        v = validate_identification(n_records=100, n_pools=10)
        rows = [(k, v[k]["coverage"], v[k]["median_tau_s"], str([round(x) for x in
                 v[k]["tau_16_84_s"]]), v[k]["rel_sd_alpha"], v[k]["bound_sqrt_2tau_T"])
                for k in ("T=3.6tau", "T=20tau")]  # fmt: skip
        p = v["pooled_30x1h"]
        parts.append("\n".join([
            "The estimator alone (`validate_identification`, exact Gauss-Markov records, "
            "tau = 1000 s, dt = 1 s, 100 records; point estimate median-unbiased):",
            "",
            table(["record", "95 % coverage", "median tau [s]", "16–84 % [s]",
                   "rel. sd(alpha)", "sqrt(2 tau/T)"], rows),
            "",
            f"Pooled 30 x 1 h ({p['pools']} pools): mean rel. error {p['rel_error_mean']:+.3f}, "
            f"sd {p['rel_error_sd']:.3f} (bound sqrt(2 tau/T) = {p['bound_sqrt_2tau_T']:.3f}), "
            f"max |rel. error| {p['max_abs_rel_error']:.3f}, coverage {p['coverage']:.2f}.",
        ]))  # fmt: skip
    plt = pyplot()
    if plt is not None:
        fig, axs = plt.subplots(1, len(figs), figsize=(4.5 * len(figs), 3.2), squeeze=False)
        for ax, (label, f) in zip(axs[0], figs.items(), strict=True):
            bins = np.logspace(1, 5, 33)
            for meth, taus in f.items():
                ax.hist(taus[np.isfinite(taus)], bins=bins, histtype="step", label=meth)
            ax.axvline(TAU_TRUE, color="k", ls="--", lw=0.8)
            ax.set(xscale="log", xlabel="identified tau, gyro x [s]", title=label)
            ax.legend(fontsize=8)
        fig.tight_layout()
        parts.append(savefig(fig, ctx, "identification_tau"))
    n, *_ = _counts(ctx.quick)
    notes = (
        "The smoothed estimate of a weakly observable state misses its smoothing error, which "
        "is correlated over tens to hundreds of seconds, so its ACF alone reads a far too fast "
        "decay. The cycle adds back the smoother's own lag covariance of that error "
        "(ALGORITHMS 6.2 step 7), Cov(e_i, e_j) = C_i ... C_{j-1} P_{j|E} with the RTS gains "
        "C_i, chained backward during the smoothing sweep from a few start epochs "
        "(`estimation.ErrorLagCovariance`); the estimate being orthogonal to its error, "
        "R_x = R_xhat + R_e is exact when the model is right. The earlier approximation "
        "R_e(m) = P exp(-t/tau_prior) (*prior_tau*) over-estimates R_e at long lags on the "
        "correctly modelled axes (their smoothing error decorrelates faster than the prior), "
        "whose tau then came out too long and was adopted. For the mis-modelled gyro x the "
        "prediction is the prior model's, and the estimate is no longer orthogonal to its "
        "error, so where gyro x is weakly observable (mid-grade) the fit reads back mostly the "
        "prior, and with an interval that covers it, nothing is adopted that tuning could "
        "iterate on. The fit leaves out the short lags, where that misfit sits, which is "
        "enough at 0.5 deg/h. The innovation likelihood on the same flights finds gyro x's tau "
        "at both sigmas: the data hold the information, and the ACF of the smoothed estimate "
        "does not extract it at mid-grade. So the pooled identification and the tuning "
        "(`navhealth identify`) use the likelihood, 31 filter runs per flight, and the report's "
        "per-flight identification (inside the 2 s cycle) stays the corrected ACF. "
        "Point estimates are median-unbiased (inside their intervals). The *truth* rows show "
        "what the estimator achieves on the process itself."
    )
    n_flights = len(cases) * (n + 2 * _counts(ctx.quick)[2])
    return Section(NAME, TITLE, "\n\n".join(parts), checks,
                   seeds=f"{SEED0}–{SEED0 + 1000 * (len(cases) - 1) + n + 200}",
                   flight_hours=n_flights * _counts(ctx.quick)[3] / 3600, notes=notes)  # fmt: skip
