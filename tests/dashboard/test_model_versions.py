"""Issue 15.4 on a database fixture: a unit analysed under model v1, its aircraft adopts v2, the
re-analysis is queued through the real service function and two of its three flights are
stored again under v2 (synthetic reports, the real ``store_results``). The trend points carry
the version each was analysed under, the trend marks the change, the replaced analysis's
statistics are kept, and the "what the change did" numbers equal the means computed here from
the reports the test stored. Runs in well under a second after migration.
"""

from __future__ import annotations

import json
from datetime import datetime, timedelta

import pytest

from navhealth.db import make_engine, make_sessionmaker
from navhealth.sensor_model import SENSORS

from .helpers import make_org, settings_for
from .test_russian import english_words

TAIL, SERIAL = "MV-1", "IMU-MV-1"


def _report(seed: int, scale: float) -> dict:
    """A report whose sensors' statistics are known: mean β_S ``scale`` times a per-sensor
    factor (so v1's are far from 1 and v2's near it)."""
    sensors = {}
    for i, sn in enumerate(SENSORS):
        mean = 1.0 + scale * (0.1 * (i + 1) + 0.01 * seed)
        sensors[sn] = {
            "state": "serviceable",
            "beta_S_max": 10.0 * mean,
            "beta_S_mean": mean,
            "F_S_max": 2.0 * mean,
            "tolerances": {"F_S_failed": 9.0, "F_S_degraded": 6.0},
        }
    sensors["gnss"] = {"state": "serviceable"}
    return {
        "schema": "navhealth.report/1",
        "sensors": sensors,
        "channels": {"gnss_vel_n": {"beta_max": 3.0, "F_max": 1.0, "state": "serviceable"}},
        "versions": {"navhealth": "test", "algorithm": "test"},
    }


@pytest.fixture(scope="module")
def unit(tmp_path_factory):
    from navhealth.fleet import service as fleet
    from navhealth.flights import reanalysis
    from navhealth.flights import service as flights
    from navhealth.flights.models import Flight, Job

    settings = settings_for(tmp_path_factory.mktemp("modelmarks"))
    org_id, _ = make_org(settings.database_url, {"mv-engineer": "engineer"})
    engine = make_engine(settings.database_url)
    sessions = make_sessionmaker(engine)
    reports: dict[str, dict[int, dict]] = {}
    with sessions.begin() as s:
        ac = fleet.get_or_create_aircraft(s, org_id=org_id, tail=TAIL)
        t0 = datetime(2026, 12, 1, 8)
        fleet.record_unit(s, aircraft=ac, kind="imu", serial=SERIAL, at=t0)
        v1 = fleet.add_model_version(s, aircraft=ac, model={"imu": {}}, source="tuned",
                                     provenance={"unit_serial": SERIAL})  # fmt: skip
        fl = []
        for k in range(3):
            f = Flight(org_id=org_id, aircraft_id=ac.id, tail=TAIL, flight_id=f"{TAIL}-{k}",
                       start_utc=t0 + timedelta(days=k), duration_s=1800.0, sha256=f"{k:064x}",
                       size_bytes=1, format="navhealth-v1", imu_serial=SERIAL)  # fmt: skip
            s.add(f)
            s.flush()
            job = flights.new_job(s, flight=f, max_attempts=3, dispatch=lambda _j: None)
            rep = _report(k, 1.0)
            reports[f.id] = {1: json.loads(json.dumps(rep))}
            flights.store_results(s, flight=f, job=job, report=rep, series=None,
                                  model_source="aircraft", model_version_id=v1.id)  # fmt: skip
            job.status = "succeeded"  # as the analysis task's end does
            fl.append(f)
        v2 = fleet.add_model_version(s, aircraft=ac, model={"imu": {}}, source="tuned",
                                     provenance={"unit_serial": SERIAL})  # fmt: skip
        queued = reanalysis.reanalyse_unit(s, org_id=org_id, aircraft_id=ac.id, serial=SERIAL,
                                           version_id=v2.id, max_attempts=3)  # fmt: skip
        # the first two analyses finish under v2; the third is still queued
        for f in fl[:2]:
            job = s.query(Job).filter(Job.flight_id == f.id, Job.status == "queued").one()
            rep = _report(fl.index(f), 0.05)
            reports[f.id][2] = json.loads(json.dumps(rep))
            flights.store_results(s, flight=f, job=job, report=rep, series=None,
                                  model_source="aircraft", model_version_id=v2.id)  # fmt: skip
            job.status = "succeeded"
        ids = [f.id for f in fl]
        ac_id = ac.id
    yield {
        "settings": settings,
        "sessions": sessions,
        "org_id": org_id,
        "aircraft_id": ac_id,
        "flights": ids,
        "queued": queued,
        "reports": reports,
        "v1": v1.id,
        "v2": v2.id,
    }
    engine.dispose()


def test_reanalysis_is_queued_for_every_flight_not_under_the_new_version(unit):
    from navhealth.flights import reanalysis

    assert unit["queued"] == unit["flights"]
    with unit["sessions"].begin() as s:  # again: the third has its job queued, the others are done
        again = reanalysis.reanalyse_unit(
            s, org_id=unit["org_id"], aircraft_id=unit["aircraft_id"], serial=SERIAL,
            version_id=unit["v2"], max_attempts=3,
        )  # fmt: skip
        assert again == []
        s.rollback()


def test_trend_points_carry_their_model_version_and_the_change(unit):
    from navhealth.fleet import repository
    from navhealth.fleet.models import Aircraft

    with unit["sessions"]() as s:
        ac = s.get_one(Aircraft, unit["aircraft_id"])
        tr = repository.trend(s, aircraft=ac, subject="accel_z", metric="beta_S_mean")
        ch = repository.trend(s, aircraft=ac, subject="gnss_vel_n", metric="F_max")
    assert [p["flight"] for p in tr["points"]] == unit["flights"]
    assert [p["model_version"] for p in tr["points"]] == [2, 2, 1]
    assert {p["model_source"] for p in tr["points"]} == {"aircraft"}
    assert [p["model_version"] for p in ch["points"]] == [2, 2, 1]  # channels too
    # the existing fields are all there
    assert {"flight", "flight_id", "start_utc", "flight_hours", "value", "state"} <= set(
        tr["points"][0]
    )
    assert tr["model_changes"] == [
        {
            "flight": unit["flights"][2],
            "flight_hours": 1.0,
            "model_version": 1,
            "model_source": "aircraft",
            "previous_model_version": 2,
            "previous_model_source": "aircraft",
        }
    ]
    expected = [unit["reports"][f][max(unit["reports"][f])]["sensors"]["accel_z"]["beta_S_mean"]
                for f in unit["flights"]]  # fmt: skip
    assert [p["value"] for p in tr["points"]] == pytest.approx(expected)


def _independent_effect(unit, sensor):
    """Means of the per-flight statistics the test stored, under v1 and under v2."""
    done = [f for f in unit["flights"] if 2 in unit["reports"][f]]
    out = {}
    for metric in ("beta_S_mean", "F_S_max"):
        before = [unit["reports"][f][1]["sensors"][sensor][metric] for f in done]
        after = [unit["reports"][f][2]["sensors"][sensor][metric] for f in done]
        out[metric] = (sum(before) / len(before), sum(after) / len(after))
    return done, out


def test_replaced_analysis_is_kept_and_the_effect_numbers_are_its_means(unit):
    from navhealth.fleet.model_effect import model_effects
    from navhealth.flights.models import FlightReport

    with unit["sessions"]() as s:
        prev = s.get_one(FlightReport, unit["flights"][0]).report["previous_analysis"]
        third = s.get_one(FlightReport, unit["flights"][2]).report
        effects = model_effects(s, aircraft_id=unit["aircraft_id"])
    assert prev["model_version"] == 1 and prev["model_version_id"] == unit["v1"]
    assert prev["sensors"]["accel_x"]["beta_S_mean"] == pytest.approx(
        unit["reports"][unit["flights"][0]][1]["sensors"]["accel_x"]["beta_S_mean"]
    )
    assert "previous_analysis" not in third  # never re-analysed under another model
    assert list(effects) == [2] and len(effects[2]) == 1
    comp = effects[2][0]
    done, _ = _independent_effect(unit, "accel_x")
    assert comp["compared_with"] == {"model_version": 1, "model_source": "aircraft"}
    assert comp["n_flights"] == 2 and comp["flights"] == done
    for sn in SENSORS:
        _, want = _independent_effect(unit, sn)
        got = comp["sensors"][sn]
        for metric, (before, after) in want.items():
            assert got[metric]["n_flights"] == 2
            assert got[metric]["before"] == pytest.approx(before, rel=1e-12)
            assert got[metric]["after"] == pytest.approx(after, rel=1e-12)
        b0, b1 = want["beta_S_mean"]
        assert got["closer_to_nominal"] is (abs(b1 - 1) < abs(b0 - 1)) is True
        assert got["distance_after"] == pytest.approx(abs(b1 - 1))
        assert got["F_S_max_lower"] is True


def test_same_version_reanalysis_keeps_the_comparison_with_the_old_model(unit):
    """A second analysis under v2 (say, once v2's tolerances are calibrated) still compares
    with v1, not with the first v2 analysis."""
    from navhealth.flights import service as flights
    from navhealth.flights.models import Flight, FlightReport

    with unit["sessions"].begin() as s:
        f = s.get_one(Flight, unit["flights"][0])
        job = flights.new_job(s, flight=f, max_attempts=3, dispatch=lambda _j: None)
        flights.store_results(s, flight=f, job=job, report=_report(0, 0.05), series=None,
                              model_source="aircraft", model_version_id=unit["v2"])  # fmt: skip
        prev = s.get_one(FlightReport, f.id).report["previous_analysis"]
        assert prev["model_version"] == 1
        s.rollback()


def test_api_history_and_the_aircraft_page_say_what_the_change_did(unit):
    from navhealth.dashboard.aircraft_figures import aircraft_figures
    from navhealth.dashboard.aircraft_queries import aircraft_view
    from navhealth.dashboard.i18n import translator
    from navhealth.dashboard.model_effect_words import effect_views
    from navhealth.fleet import repository
    from navhealth.fleet.models import Aircraft

    with unit["sessions"]() as s:
        ac = s.get_one(Aircraft, unit["aircraft_id"])
        info = repository.sensor_model_info(s, aircraft=ac, sensor="gyro_y")
        views = {}
        for lang in ("en", "ru"):
            view = aircraft_view(s, aircraft=ac)
            aircraft_figures(view, lang)
            views[lang] = (view, effect_views(view["effects"], translator(lang), lang))
    _, want = _independent_effect(unit, "gyro_y")
    v2 = [v for v in info["versions"] if v["version"] == 2][0]
    assert [v["effect"] for v in info["versions"] if v["version"] == 1] == [[]]
    (eff,) = v2["effect"]
    assert eff["n_flights"] == 2 and eff["closer_to_nominal"] is True
    assert eff["beta_S_mean"]["before"] == pytest.approx(want["beta_S_mean"][0])
    assert eff["beta_S_mean"]["after"] == pytest.approx(want["beta_S_mean"][1])

    view, ev = views["en"]
    fig = next(x for x in view["sensors"] if x["sensor"] == "accel_z")["figures"]["F_S_max"]
    hovers = [t for tr in fig["data"] for t in tr.get("text") or []]
    assert sum("model v2" in h for h in hovers) == 2 and sum("model v1" in h for h in hovers) == 1
    marks = [a["text"] for a in fig["layout"]["annotations"]]
    assert "model v1" in marks  # the change back at the third flight (still under v1)
    (e,) = ev
    assert e["head"].startswith("model v2 against model v1, on 2 flights")
    assert "closer to nominal 1 on 6 of 6 sensors" in e["head"]
    row = next(r for r in e["rows"] if r["sensor"] == "gyro_y")
    assert row["beta_before"] == pytest.approx(want["beta_S_mean"][0])
    assert row["fs_after"] == pytest.approx(want["F_S_max"][1])
    assert row["closer"] == "yes"

    view_ru, ev_ru = views["ru"]
    fig_ru = next(x for x in view_ru["sensors"] if x["sensor"] == "accel_z")["figures"]["F_S_max"]
    texts = [ev_ru[0]["head"]] + [t for tr in fig_ru["data"] for t in tr.get("text") or []]
    texts += [a["text"] for a in fig_ru["layout"]["annotations"]]
    assert "модель v2" in ev_ru[0]["head"]
    assert not [w for t in texts for w in english_words(f"<p>{t}</p>")]


def test_the_aircraft_page_renders_the_comparison_in_both_languages(unit):
    from fastapi.testclient import TestClient

    from navhealth.main import create_app

    from .helpers import login

    with TestClient(create_app(unit["settings"])) as c:
        login(c, "mv-engineer")
        c.cookies.set("navhealth_lang", "en")
        page = c.get(f"/aircraft/{TAIL}").text
        assert "What the model change did" in page and "model v2 against model v1" in page
        c.cookies.set("navhealth_lang", "ru")
        page_ru = c.get(f"/aircraft/{TAIL}").text
    assert "Что изменила смена модели" in page_ru
    assert "модель v2 (после) и модель v1 (до)" in page_ru
    assert english_words(page_ru) == []


def test_bias_limit_is_the_current_versions(unit):
    """The bias prognosis's limit is ±3 bias_sigma of the aircraft's highest model version
    (the band of the bias trend), not of the model a flight happened to use; a version without
    a bias sigma gives "insufficient data: no bias limit", not a made-up limit."""
    from navhealth.dashboard.aircraft_queries import aircraft_view
    from navhealth.dashboard.outlook_queries import current_models
    from navhealth.dashboard.sensor_outlook import BIAS_LIMIT_SIGMA
    from navhealth.fleet import service as fleet
    from navhealth.fleet.models import Aircraft
    from navhealth.sensor_model import default_model

    with unit["sessions"]() as s:
        ac = s.get_one(Aircraft, unit["aircraft_id"])
        top = fleet.current_model_version(s, aircraft_id=ac.id)
        assert current_models(s, [ac.id])[ac.id] == top.model == {"imu": {}}  # the fixture's
        for x in aircraft_view(s, aircraft=ac)["sensors"]:
            assert x["outlook"].bias_limit is None and x["outlook"].bias.reason == "no_limit"
        model = default_model()
        model.axis("gyro_x").bias_sigma *= 2.0
        v3 = fleet.add_model_version(s, aircraft=ac, model=model.to_dict(), source="manual")
        assert current_models(s, [ac.id])[ac.id] == v3.model
        view = aircraft_view(s, aircraft=ac)
        s.rollback()
    for x in view["sensors"]:
        want = BIAS_LIMIT_SIGMA * model.axis(x["sensor"]).bias_sigma
        assert x["outlook"].bias_limit == pytest.approx(want)
