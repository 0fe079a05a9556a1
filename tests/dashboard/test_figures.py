"""Figure dicts: the expected traces, tolerance shapes, markers, and every out-of-tolerance
point present after down-sampling; the stored-series adapter feeds every flight figure kind."""

from __future__ import annotations

import numpy as np

from navhealth.dashboard.figures import flight_figures, series_from_stored
from navhealth.dashboard.trend_figures import trend_figure


def _points(values, states=None):
    return [
        {
            "flight": f"fl_{i}",
            "flight_id": f"T-{i:04d}",
            "flight_hours": 0.5 * i,
            "value": v,
            "state": (states or {}).get(i, "serviceable"),
        }
        for i, v in enumerate(values)
    ]


def test_trend_figure_keeps_every_violation_and_draws_tolerances():
    rng = np.random.default_rng(3)
    values = rng.uniform(1.0, 5.0, 1000)
    bad = [17, 400, 401, 998]
    values[bad] = [11.0, 15.0, 30.0, 12.5]
    pts = _points(values.tolist(), {i: "failed" for i in bad})
    fig = trend_figure(
        pts,
        title="accel_x: F_S max",
        ytitle="F_S",
        limits=[("degraded", 9.8), ("failed", 13.0)],
        markers=[{"hours": 100.0, "kind": "replacement", "label": "imu S2"}],
        state_names={"serviceable": "исправен", "failed": "неисправен"},
        max_points=100,
    )
    drawn = [y for tr in fig["data"][1:] for y in tr["y"]]
    assert len(drawn) < 200
    for v in values[bad]:
        assert v in drawn
    names = [tr["name"] for tr in fig["data"]]
    assert "неисправен" in names and "исправен" in names
    failed = next(tr for tr in fig["data"] if tr["name"] == "неисправен")
    assert sorted(failed["y"]) == sorted(values[bad].tolist())
    assert failed["marker"]["symbol"] == "x"  # shape as well as colour
    lines = [s for s in fig["layout"]["shapes"] if s["type"] == "line" and s.get("xref") == "paper"]
    assert [(s["y0"], s["y1"]) for s in lines] == [(9.8, 9.8), (13.0, 13.0)]
    vlines = [s for s in fig["layout"]["shapes"] if s.get("yref") == "paper"]
    assert vlines[0]["x0"] == 100.0 and vlines[0]["name"] == "replacement"
    assert any("imu S2" in a["text"] for a in fig["layout"]["annotations"])


def test_trend_figure_band_and_interval():
    pts = _points([0.1, -0.2, 0.9, 0.0])
    for p, (lo, hi) in zip(pts, [(0.0, 0.2), (-0.3, -0.1), (0.5, None), (None, None)], strict=True):
        p["lo"], p["hi"] = lo, hi
    fig = trend_figure(pts, title="t", ytitle="y", band=(-0.5, 0.5, "±3σ"), max_points=2)
    rect = [s for s in fig["layout"]["shapes"] if s["type"] == "rect"]
    assert rect and (rect[0]["y0"], rect[0]["y1"]) == (-0.5, 0.5)
    tr = fig["data"][1]
    assert 0.9 in tr["y"]  # outside the band: kept even with a budget of 2
    ey = tr["error_y"]
    i = tr["y"].index(0.1)
    assert abs(ey["array"][i] - 0.1) < 1e-12 and abs(ey["arrayminus"][i] - 0.1) < 1e-12


def _stored():
    t = [100.0 + k for k in range(50)]
    cols = {"t": t}
    for s in ("accel_x", "gyro_z"):
        cols[f"beta_S_{s}"] = [1.0 + 0.01 * k for k in range(50)]
        cols[f"bias_{s}"] = [1e-4] * 50
    cols["beta_gnss_pos_n"] = [0.5] * 49 + [40.0]
    report = {
        "model_used": {
            "accel": {"x": {"bias_sigma": 1e-3, "tau_s": 300.0}},
            "gyro": {"z": {"bias_sigma": 4.8e-7, "tau_s": 300.0}},
        },
        "tolerances": {
            "gamma2": 5.24,
            "eta2_N": 1.77,
            "N": 30,
            "beta_gross": 28.4,
            "sensors": {"sensors": {"accel_x": {"failed": 13.0, "degraded": 9.8}}},
        },
        "sensors": {
            "accel_x": {
                "state": "failed",
                "F_S_max": 40.0,
                "first_violation_s": 12.0,
                "onset_s": 10.5,
                "evidence": [{"statistic": "F_S", "value": 40.0, "t_s": 20.0}],
                "acf": {"dt_s": 6.0, "r": [1e-6, 8e-7, 6e-7]},
                "identified": {"tau_s": 250.0, "sigma": 9e-4},
            },
            "gyro_z": {
                "state": "serviceable",
                "tolerances": {"F_S_failed": 12.0, "F_S_degraded": 9.0},
            },
        },
        "channels": {"gnss_pos_n": {"state": "serviceable"}},
        "glitches": [{"t_s": 49.0, "channel": "gnss_pos_n", "beta": 40.0}],
    }
    return cols, report


def test_stored_series_feeds_every_flight_figure_kind():
    cols, report = _stored()
    figs = flight_figures(series_from_stored(cols, report))
    assert set(figs) == {
        "estimate_accel_x",
        "statistics_accel_x",
        "correlation_accel_x",
        "estimate_gyro_z",
        "statistics_gyro_z",
        "correlation_gyro_z",
        "channel_gnss_pos_n",
    }
    est = figs["estimate_accel_x"]
    assert [tr["name"] for tr in est["data"]] == ["smoothed (mean per s)", "a-priori ±σ"]
    assert est["data"][0]["x"][0] == 0.0  # time since the start
    # first violation and onset estimate: two labelled vertical lines (text, not colour alone)
    vlines = {sh["name"]: sh["x0"] for sh in est["layout"]["shapes"] if sh.get("yref") == "paper"}
    assert vlines == {"first violation": 12.0, "onset (est.)": 10.5}
    assert [a["text"] for a in est["layout"]["annotations"]] == [
        "first violation 12 s",
        "onset (est.) 10 s",
    ]
    assert "shapes" not in figs["estimate_gyro_z"]["layout"] or not [
        sh for sh in figs["estimate_gyro_z"]["layout"]["shapes"] if sh.get("yref") == "paper"
    ]
    stat = figs["statistics_accel_x"]
    tol = {tr["name"]: tr["y"][0] for tr in stat["data"] if "tolerance" in tr["name"]}
    assert tol == {"degraded tolerance 9.8": 9.8, "failed tolerance 13": 13.0}
    assert stat["data"][1]["x"] == [20.0] and stat["data"][1]["y"] == [40.0]
    gz = {tr["name"] for tr in figs["statistics_gyro_z"]["data"]}
    assert "failed tolerance 12" in gz  # from the sensor's own tolerances
    ch = figs["channel_gnss_pos_n"]
    names = [tr["name"] for tr in ch["data"]]
    assert "glitch (β > β_gross)" in names and "β_gross = 28.4" in names
    assert max(ch["data"][0]["y"]) == 40.0  # the per-second maximum is drawn, not hidden
    acf = figs["correlation_accel_x"]
    assert [tr["name"] for tr in acf["data"]] == [
        "empirical R̂(τ)",
        "a-priori model: τ = 300 s",
        "identified: τ = 250 s",
    ]


def test_log_axis_annotations_are_placed_in_decades():
    fig = trend_figure(
        _points([1.0, 2.0]), title="t", ytitle="y", limits=[("failed", 100.0)], log_y=True
    )
    assert fig["layout"]["yaxis"]["type"] == "log"
    assert fig["layout"]["annotations"][0]["y"] == 2.0  # log10(100): plotly's log-axis rule
    assert fig["layout"]["shapes"][0]["y0"] == 100.0  # shapes stay in data units
