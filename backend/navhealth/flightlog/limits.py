"""Resource and plausibility limits applied by the flight-log reader."""

from __future__ import annotations

from dataclasses import dataclass, replace

GIB = 1 << 30
MIB = 1 << 20
KIB = 1 << 10

#: an archive may expand to at most this many bytes per uploaded byte (real logs: 2-5)
EXPANSION_FACTOR = 8
#: and never to more than this, whatever the upload limit [bytes]
MAX_EXPANDED_BYTES = 1 * GIB


@dataclass(frozen=True)
class Limits:
    """Limits the reader enforces; every one is documented in docs/flightlog-v1.md.

    Archive limits are checked on the sizes the ZIP directory declares *and* while
    decompressing, so a lying header cannot bypass them.
    """

    #: most members an archive may list (the format has five names)
    max_members: int = 16
    #: largest central directory of an archive [bytes], checked before it is walked (it
    #: bounds how many entries any reader or sniffer can be made to look at)
    max_directory_bytes: int = 64 * KIB
    #: largest uncompressed size of one member [bytes]
    max_member_bytes: int = 1 * GIB
    #: largest uncompressed size of all members together [bytes]
    max_total_bytes: int = 1 * GIB
    #: largest manifest.json [bytes]
    max_manifest_bytes: int = 1 * MIB
    #: largest uncompressed/compressed ratio of a member ...
    max_ratio: float = 200.0
    #: ... checked for members that expand beyond this many bytes
    ratio_min_bytes: int = 1 * MIB
    #: an IMU time step over this many nominal periods (1/imu.rate_hz) is a gap
    max_gap_periods: float = 5.0
    #: manifest imu.rate_hz may differ from 1/median(dt) by this fraction
    rate_tolerance: float = 0.1
    #: largest plausible specific force magnitude |f| [m/s^2]
    max_specific_force: float = 200.0
    #: largest plausible angular rate magnitude |omega| [rad/s]
    max_angular_rate: float = 20.0
    #: plausible altitude range [m] (GNSS, air data, truth, manifest initial)
    min_alt_m: float = -500.0
    max_alt_m: float = 30000.0
    #: largest plausible speed |v| [m/s] and true airspeed [m/s]
    max_speed_mps: float = 1000.0
    #: window at the start that must be stationary when the manifest has no attitude [s]
    stationary_window_s: float = 2.0
    #: stationary: |mean omega| and max |omega_k| over the window [rad/s]
    stationary_mean_rate: float = 0.01
    stationary_max_rate: float = 0.1
    #: stationary: ||mean f| - gamma| and max ||f_k| - gamma| over the window [m/s^2]
    stationary_mean_force: float = 0.2
    stationary_max_force: float = 2.0
    #: rows reported one by one per (member, check, column) before a summary problem
    max_rows_per_check: int = 20


DEFAULT_LIMITS = Limits()


def for_upload(max_upload_bytes: int, base: Limits = DEFAULT_LIMITS) -> Limits:
    """``base`` with the expanded-size limits scaled to an upload limit.

    Parameters
    ----------
    max_upload_bytes : int
        The service's upload limit (``NAVHEALTH_MAX_UPLOAD_MB``).
    base : Limits
        The other limits.

    Returns
    -------
    Limits
        Members and archive may expand to ``EXPANSION_FACTOR`` times the upload limit, at most
        ``MAX_EXPANDED_BYTES`` (and never more than ``base`` allows).
    """
    cap = max(1, min(MAX_EXPANDED_BYTES, EXPANSION_FACTOR * int(max_upload_bytes)))
    return replace(
        base,
        max_member_bytes=min(base.max_member_bytes, cap),
        max_total_bytes=min(base.max_total_bytes, cap),
    )
