"""Fault specifications (``SENSOR:KIND:START:MAG[:DURATION]``) and their effect on a signal.

Notes
-----
Sensors: ``accel_x … gyro_z`` (IMU axes), ``gnss_pos``, ``gnss_vel``, ``baro`` (DESIGN.md
section 7). Times are seconds on the flight log's one clock (seconds since ``start_utc``;
the first IMU sample is ``t = 0``). A fault is active on ``[start_s, start_s + duration_s)``,
or from ``start_s`` to the end of the flight when ``duration_s`` is None (``spikes`` default to
10 s).

Kinds and magnitudes (SI, or ``Nsigma`` = N times the unit's model sigma, see
:func:`resolve_magnitude`):

``step``
    constant offset MAG (m/s^2, rad/s, m, m/s) while active.
``ramp``
    offset growing at MAG per second from ``start_s`` (zero outside the active window).
``noise``
    the white-noise density (IMU) or noise sigma (GNSS, baro) is multiplied by MAG
    (dimensionless; ``Nsigma`` is rejected).
``stuck``
    the output is frozen at its value at ``start_s`` (the last sample at or before it); MAG is
    ignored and may be empty.
``spikes``
    GNSS and baro only: every epoch in the window carries an outlier of size MAG with a random
    sign per axis.
``tau``
    IMU only: the Gauss-Markov correlation time becomes MAG seconds (sigma kept).
``scale``
    IMU only: a scale-factor change, the axis' output (every error term included) is
    multiplied by ``1 + MAG``; MAG is a fraction (``0.01``) or ``Nppm`` (``5000ppm`` = 0.005),
    > -1; ``Nsigma`` is rejected.

For an IMU axis, ``step`` and ``ramp`` are integrated exactly over each increment's interval
``(t[k-1], t[k]]`` (:func:`interval_integral`); ``noise``, ``scale``, ``stuck`` and ``tau`` act
on the increments whose mid-interval time ``t[k] - dt/2`` lies in the active window. GNSS and baro
faults act on epochs ``t`` in the window; GNSS faults apply to all three NED axes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from navhealth.sensor_model import SENSORS, SensorModel

FloatArray = NDArray[np.float64]

__all__ = [
    "FAULT_KINDS",
    "FAULT_SENSORS",
    "PPM",
    "SPIKES_DEFAULT_DURATION_S",
    "FaultSpec",
    "active_mask",
    "interval_integral",
    "parse_fault",
    "resolve_magnitude",
    "hold_frozen",
    "sampled_offset",
    "stuck_mask",
]

FAULT_SENSORS = (*SENSORS, "gnss_pos", "gnss_vel", "baro")
FAULT_KINDS = ("step", "ramp", "noise", "stuck", "spikes", "tau", "scale")
SPIKES_DEFAULT_DURATION_S = 10.0

_IMU_KINDS = ("step", "ramp", "noise", "stuck", "tau", "scale")
#: the ``ppm`` suffix of a ``scale`` magnitude
PPM = 1e-6
_AIDING_KINDS = ("step", "ramp", "noise", "stuck", "spikes")


@dataclass(frozen=True)
class FaultSpec:
    """One injected fault.

    Attributes
    ----------
    sensor : str
        ``accel_x`` … ``gyro_z``, ``gnss_pos``, ``gnss_vel`` or ``baro``.
    kind : str
        ``step``, ``ramp``, ``noise``, ``stuck``, ``spikes``, ``tau`` or ``scale``.
    start_s : float
        Start time, seconds since ``start_utc``, >= 0.
    magnitude : float or None
        Size in SI units (``scale``: the fraction, ppm already converted), or the multiple of
        the model sigma when ``magnitude_in_sigma``; None only for ``stuck``.
    magnitude_in_sigma : bool
        Whether ``magnitude`` counts model sigmas (``20sigma``).
    duration_s : float or None
        Length of the active window [s]; None means until the end (``spikes``: 10 s).
    """

    sensor: str
    kind: str
    start_s: float
    magnitude: float | None = None
    magnitude_in_sigma: bool = False
    duration_s: float | None = None

    def __post_init__(self) -> None:
        problem = _check(self)
        if problem:
            raise ValueError(f"fault {self.to_text()!r}: {problem}")

    @property
    def end_s(self) -> float:
        """End of the active window (``inf`` when open-ended)."""
        duration = self.duration_s
        if duration is None and self.kind == "spikes":
            duration = SPIKES_DEFAULT_DURATION_S
        return math.inf if duration is None else self.start_s + duration

    @property
    def is_imu(self) -> bool:
        """True for an accelerometer or gyro axis."""
        return self.sensor in SENSORS

    def to_text(self) -> str:
        """The CLI form ``SENSOR:KIND:START:MAG[:DURATION]``."""
        if self.magnitude is None:
            mag = ""
        else:
            mag = f"{self.magnitude:g}" + ("sigma" if self.magnitude_in_sigma else "")
        text = f"{self.sensor}:{self.kind}:{self.start_s:g}:{mag}"
        return text if self.duration_s is None else f"{text}:{self.duration_s:g}"


def _check(spec: FaultSpec) -> str | None:
    """First problem of a FaultSpec, or None."""
    if spec.sensor not in FAULT_SENSORS:
        return f"unknown sensor {spec.sensor!r}; expected one of {', '.join(FAULT_SENSORS)}"
    if spec.kind not in FAULT_KINDS:
        return f"unknown kind {spec.kind!r}; expected one of {', '.join(FAULT_KINDS)}"
    allowed = _IMU_KINDS if spec.sensor in SENSORS else _AIDING_KINDS
    if spec.kind not in allowed:
        return (
            f"kind {spec.kind!r} does not apply to {spec.sensor}; use one of {', '.join(allowed)}"
        )
    if not (math.isfinite(spec.start_s) and spec.start_s >= 0):
        return f"start {spec.start_s!r} must be a time >= 0 s"
    if spec.duration_s is not None and not (math.isfinite(spec.duration_s) and spec.duration_s > 0):
        return f"duration {spec.duration_s!r} must be > 0 s"
    mag = spec.magnitude
    if mag is None:
        if spec.kind != "stuck":
            return f"kind {spec.kind!r} needs a magnitude"
        return None
    if not math.isfinite(mag):
        return f"magnitude {mag!r} must be finite"
    if spec.magnitude_in_sigma and spec.kind in ("noise", "tau", "scale"):
        unit = {"noise": "a dimensionless factor", "tau": "seconds",
                "scale": "a fraction or ppm"}[spec.kind]  # fmt: skip
        return f"a {spec.kind!r} magnitude is {unit}, not a multiple of sigma"
    if spec.kind == "noise" and mag < 0:
        return f"noise factor {mag!r} must be >= 0"
    if spec.kind == "tau" and mag <= 0:
        return f"correlation time {mag!r} must be > 0 s"
    if spec.kind == "scale" and mag <= -1:
        return f"scale-factor change {mag!r} must be > -1 (the output times 1 + MAG > 0)"
    return None


def parse_fault(text: str) -> FaultSpec:
    """Parse ``SENSOR:KIND:START:MAG[:DURATION]`` (the CLI's ``--fault``).

    ``MAG`` is a number in SI units or ``Nsigma`` (N times the unit's model sigma); it may be
    empty for ``stuck``; a ``scale`` change is a fraction or ``Nppm`` (stored as the
    fraction). ``DURATION`` is in seconds.

    Raises
    ------
    ValueError
        Naming the fault text and the bad part, e.g.
        ``fault 'accel_x:boom:500:1': unknown kind 'boom'; expected one of step, ramp, ...``.
    """
    where = f"fault {text!r}"
    parts = text.strip().split(":")
    if not 3 <= len(parts) <= 5:
        raise ValueError(
            f"{where}: expected SENSOR:KIND:START:MAG[:DURATION], got {len(parts)} parts"
        )
    sensor, kind = parts[0].strip(), parts[1].strip().lower()
    if sensor not in FAULT_SENSORS:
        raise ValueError(
            f"{where}: unknown sensor {sensor!r}; expected one of {', '.join(FAULT_SENSORS)}"
        )
    if kind not in FAULT_KINDS:
        raise ValueError(
            f"{where}: unknown kind {kind!r}; expected one of {', '.join(FAULT_KINDS)}"
        )
    start = _number(parts[2], where, "start")
    mag_text = parts[3].strip() if len(parts) > 3 else ""
    in_sigma = False
    magnitude: float | None = None
    if mag_text:
        per = 1.0
        if mag_text.lower().endswith("sigma"):
            in_sigma = True
            mag_text = mag_text[: -len("sigma")].strip()
        elif mag_text.lower().endswith("ppm"):
            if kind != "scale":
                raise ValueError(f"{where}: only a scale magnitude may be given in ppm")
            per = PPM
            mag_text = mag_text[: -len("ppm")].strip()
        magnitude = _number(mag_text, where, "magnitude") * per
    duration = _number(parts[4], where, "duration") if len(parts) > 4 and parts[4].strip() else None
    try:
        return FaultSpec(sensor, kind, start, magnitude, in_sigma, duration)
    except ValueError as exc:  # re-word with the user's own text
        raise ValueError(f"{where}: {str(exc).split(': ', 1)[1]}") from None


def _number(text: str, where: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{where}: {what} {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{where}: {what} {text.strip()!r} must be finite")
    return value


def resolve_magnitude(spec: FaultSpec, model: SensorModel) -> FloatArray:
    """The fault's magnitude in SI units, per axis.

    ``Nsigma`` is resolved against the (true) model: an IMU axis's ``bias_sigma``, the baro
    ``bias_sigma_m``, and for GNSS (which has no bias sigma) the per-axis ``pos_sigma_m`` or
    ``vel_sigma_mps``.

    Returns
    -------
    ndarray, shape (1,) for an IMU axis or baro, (3,) for gnss_pos / gnss_vel (NED)
        NaN for ``stuck`` without a magnitude.
    """
    n_axes = 3 if spec.sensor.startswith("gnss") else 1
    if spec.magnitude is None:
        return np.full(n_axes, np.nan)
    if not spec.magnitude_in_sigma:
        return np.full(n_axes, float(spec.magnitude))
    if spec.sensor in SENSORS:
        sigma = np.array([model.axis(spec.sensor).bias_sigma])
    elif spec.sensor == "gnss_pos":
        sigma = np.asarray(model.gnss.pos_sigma_m, float)
    elif spec.sensor == "gnss_vel":
        sigma = np.asarray(model.gnss.vel_sigma_mps, float)
    else:
        if model.baro is None:
            raise ValueError(
                f"fault {spec.to_text()!r}: the model has no baro block to resolve sigma"
            )
        sigma = np.array([model.baro.bias_sigma_m])
    return spec.magnitude * sigma


def active_mask(spec: FaultSpec, t: FloatArray) -> NDArray[np.bool_]:
    """``start_s <= t < end_s`` for sample times ``t``."""
    t = np.asarray(t, float)
    return (t >= spec.start_s) & (t < spec.end_s)


def interval_integral(
    spec: FaultSpec, magnitude: float, t_lo: FloatArray, t_hi: FloatArray
) -> FloatArray:
    """Exact integral of a ``step`` or ``ramp`` offset over each interval ``(t_lo, t_hi]``.

    ``step``: ``MAG * |overlap|``; ``ramp``: ``MAG/2 [(b - t0)^2 - (a - t0)^2]`` over the overlap
    ``[a, b]`` of the interval with the active window (``t0 = start_s``). Zero for other kinds.
    """
    t_lo, t_hi = np.asarray(t_lo, float), np.asarray(t_hi, float)
    if spec.kind not in ("step", "ramp"):
        return np.zeros(np.broadcast_shapes(t_lo.shape, t_hi.shape))
    a = np.maximum(t_lo, spec.start_s)
    b = np.minimum(t_hi, spec.end_s)
    b = np.maximum(a, b)  # empty overlap -> zero length
    if spec.kind == "step":
        return magnitude * (b - a)
    return 0.5 * magnitude * ((b - spec.start_s) ** 2 - (a - spec.start_s) ** 2)


def sampled_offset(spec: FaultSpec, magnitude: FloatArray, t: FloatArray) -> FloatArray:
    """Value of a ``step`` / ``ramp`` offset at epochs ``t``, shape ``(len(t), len(magnitude))``."""
    t = np.asarray(t, float)
    magnitude = np.atleast_1d(np.asarray(magnitude, float))
    on = active_mask(spec, t)[:, np.newaxis]
    if spec.kind == "step":
        return np.where(on, magnitude, 0.0)
    if spec.kind == "ramp":
        return np.where(on, magnitude * (t - spec.start_s)[:, np.newaxis], 0.0)
    return np.zeros((t.size, magnitude.size))


def stuck_mask(spec: FaultSpec, t: FloatArray) -> NDArray[np.bool_]:
    """Samples a ``stuck`` fault freezes: ``start_s < t < end_s`` (the sample at START is kept)."""
    t = np.asarray(t, float)
    return (t > spec.start_s) & (t < spec.end_s)


def hold_frozen(values: FloatArray, frozen: NDArray[np.bool_]) -> FloatArray:
    """Copy of ``values`` where each frozen sample repeats the last unfrozen one before it.

    ``values`` has samples on axis 0; a frozen run at the very start repeats sample 0.
    """
    values = np.asarray(values)
    idx = np.arange(len(values))
    src = np.maximum.accumulate(np.where(frozen, -1, idx))  # last unfrozen index <= k
    return values[np.maximum(src, 0)]
