"""Plain-language maintenance advisories for the units not serviceable (ALGORITHMS 7).

The action follows the fault's kind when one was estimated (:mod:`hypotheses`): recalibrate
for a bias step within :data:`RECALIBRATE_MAX_SIGMA` or a scale-factor change within the fault
block's ``recalibrate_max_ppm`` (:func:`hypotheses.scale_recalibrate_max`), replace for a stuck
or noisier output, a drift, a larger step or scale change; for the GNSS and baro, check the
antenna, cabling and receiver.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .decision import UnitDecision

#: a bias step up to this many in-run bias sigmas is a calibration matter (the unit works and
#: its bias moved: 100 mg / 10 deg/h for the mid-grade model, the bias range such units are
#: specified for); larger steps, drifts, stuck and noisier outputs call for replacement
RECALIBRATE_MAX_SIGMA = 100.0

_SENSOR_WORDS = {
    "accel": ("accelerometer", "Accelerometer"),
    "gyro": ("gyro", "Gyro"),
}


def _fault_words(fault: dict[str, Any] | None) -> str:
    """ ", a bias step of 0.0193 m/s^2 (19 sigma)" and the like, from a ``fault`` block."""
    if not fault:
        return ""
    kind, mag, unit = fault["kind"], fault["magnitude"], fault["unit"]
    sig = fault.get("magnitude_sigma")
    size = f" ({abs(sig):.0f} sigma)" if sig is not None else ""
    if fault.get("channel") == "velocity":
        return f", its velocity biased by {mag:.3g} {unit} (position consistent with the INS)"
    if fault.get("channel") == "position":
        return f", its position drifting at {mag:.3g} {unit} (velocity consistent with the INS)"
    if kind == "step":
        return f", a bias step of {mag:.3g} {unit}{size}"
    if kind == "ramp":
        return f", a bias drifting at {mag:.3g} {unit}"
    if kind == "stuck":
        return f", its output stuck at {mag:.3g} {unit}"
    if kind == "scale":
        return f", its scale factor changed by {mag * 1e6:.0f} ppm ({100 * mag:.2g} %)"
    return f", its noise {mag:.2g} times the model's"


def _fault_action(fault: dict[str, Any] | None) -> str | None:
    """``recalibrate`` for a bias step within :data:`RECALIBRATE_MAX_SIGMA` or a scale-factor
    change within ``recalibrate_max_ppm``, ``replace`` for a stuck or noisier output, a drift or
    a bias or scale change beyond it; None without a fault block."""
    if not fault:
        return None
    sig = fault.get("magnitude_sigma")
    if fault["kind"] == "step" and sig is not None and abs(sig) <= RECALIBRATE_MAX_SIGMA:
        return "recalibrate"
    limit = fault.get("recalibrate_max_ppm")
    if fault["kind"] == "scale" and limit is not None and abs(fault["magnitude"]) * 1e6 <= limit:
        return "recalibrate"
    return "replace"


def advisories(
    decisions: dict[str, UnitDecision], *, imu_serial: str | None, gnss_serial: str | None
) -> list[dict[str, Any]]:
    """Plain-language maintenance advisories for every unit not serviceable.

    A unit is dated by its onset estimate ("from about t = ... s"), else by its first
    violation.
    """
    out: list[dict[str, Any]] = []
    for name, d in decisions.items():
        if d.state == "serviceable":
            continue
        # the onset estimate says when the fault began; the first violation is the fallback
        if d.onset_s is not None:
            when = f" from about t = {d.onset_s:.0f} s"
        elif d.first_violation_s is not None:
            when = f" from t = {d.first_violation_s:.0f} s"
        else:
            when = ""
        ev = d.evidence[0] if d.evidence else {}
        stat = ""
        if "value" in ev and "tolerance" in ev:
            stat = f" ({ev['statistic']} {ev['value']:.3g} > {ev['tolerance']:.3g})"
        if name in ("gnss", "baro"):
            label = "GNSS receiver" if name == "gnss" else "Barometric altimeter"
            serial = f" {gnss_serial}" if name == "gnss" and gnss_serial else ""
            stat += _fault_words(d.fault)
            if d.state == "failed":
                text = (
                    f"{label}{serial} out of tolerance{when}{stat}: inspect the antenna, "
                    "cabling and receiver; its fixes were down-weighted while out of tolerance."
                )
            else:
                text = (
                    f"{label}{serial} glitching or degraded{when}{stat}: check the antenna "
                    "and RF environment; monitor on the next flights."
                )
        else:
            kind, axis = name.split("_")
            word = _SENSOR_WORDS[kind][1]
            serial = f" of IMU {imu_serial}" if imu_serial else ""
            amb = " Isolation is ambiguous: verify with a bench test." if d.ambiguous else ""
            sec = f" A second fault, with {d.secondary_to} also failed." if d.secondary_to else ""
            kind = _fault_words(d.fault)
            action = _fault_action(d.fault)
            if action == "recalibrate":
                what = "scale factor" if (d.fault or {}).get("kind") == "scale" else "bias"
                text = (
                    f"{word} {axis.upper()}{serial} {d.state}{when}{stat}{kind}: within the "
                    f"{what} it can be calibrated for; recalibrate the IMU and watch its trend "
                    f"on the next flights.{sec}{amb}"
                )
            elif d.state == "failed" or action == "replace":
                text = (
                    f"{word} {axis.upper()}{serial} {d.state}{when}{stat}{kind}: replace the "
                    f"IMU or send it for repair; re-run calibration after replacement.{sec}{amb}"
                )
            else:
                text = (
                    f"{word} {axis.upper()}{serial} degraded{when}{stat}{kind}: schedule a "
                    f"calibration check and watch its trend on the next flights.{sec}{amb}"
                )
        out.append(
            {
                "sensor": name,
                "severity": "high" if d.state == "failed" else "medium",
                "state": d.state,
                "text": text,
            }
        )
    return out
