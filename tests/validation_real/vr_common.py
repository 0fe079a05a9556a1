"""Shared helpers of the real-data validation (tests/validation_real): data paths, the
rtklibexplorer ZIP, the RTK reference, GNSS degradation, errors against the reference, and
small figures. Nothing here imports pytest (the runner is a plain script)."""

from __future__ import annotations

import dataclasses
import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navhealth.flightlog.log import FlightLog, GnssData
from navhealth.flightlog.readers.rtklib import parse_pos
from navhealth.kinematics.earth import ned_offset_m, radii
from navhealth.kinematics.rotations import quat_to_dcm

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT.parent / "shared" / "data"
RTK = "rtklibexplorer-gnss-imu/data/"
SETS = {
    # name: (imu csv, .pos, imu_rotation_deg sensor -> body, lever arm body FRD [m])
    "drive": (
        "drive_0708/imu_1934.csv",
        "drive_0708/gnss_1934_sf.pos",
        [180, 0, 180],
        [0, 0.05, 0],
    ),
    "walk": ("walk_0827/imu_1730.csv", "walk_0827/gnss_1730_sf.pos", [180, 0, -90], [0, 0, 0]),
}


@dataclass
class Section:
    """One study's markdown section, its headline numbers and its pass/fail lines."""

    name: str
    markdown: str
    numbers: dict = field(default_factory=dict)
    checks: list[tuple[str, bool]] = field(default_factory=list)


def have_data() -> bool:
    """True when ../shared/data holds the files the studies read."""
    return (DATA / RTK / SETS["drive"][0]).is_file() and (
        DATA / "ardupilot-erlerobot-logs/pxf/copter/26-11-2014/181.BIN"
    ).is_file()


def rtklib_zip(tmp: Path, which: str, imu_time_offset_s: float = 0.0) -> Path:
    """ZIP of one rtklibexplorer set (IMU CSV, .pos, .tag, options.json) for ``read_any``."""
    imu, pos, rot, lever = SETS[which]
    out = tmp / f"{which}{'' if not imu_time_offset_s else f'_{imu_time_offset_s:+g}'}.zip"
    opts = {"imu_rotation_deg": rot, "lever_arm_m": lever, "tail": f"RTKX-{which}"}
    if imu_time_offset_s:
        opts["imu_time_offset_s"] = imu_time_offset_s
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.write(DATA / RTK / imu, "imu.csv")
        zf.write(DATA / RTK / pos, "gnss.pos")
        zf.write(DATA / RTK / (imu + ".tag"), "imu.csv.tag")
        zf.writestr("options.json", json.dumps(opts))
    return out


@dataclass(frozen=True)
class Reference:
    """RTKLIB .pos epochs on the flight log's clock (radians, metres); ``fixed`` = Q is 1."""

    t: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    h: np.ndarray
    v_n: np.ndarray
    q: np.ndarray
    fixed: np.ndarray


def rtk_reference(log: FlightLog, which: str) -> Reference:
    """Parse the set's .pos (the reader does not keep Q); fixed and float epochs."""
    text = (DATA / RTK / SETS[which][1]).read_text()
    pos, probs = parse_pos(text, "pos")
    assert not probs, probs
    t = pos["t"] - float(log.manifest.extra["file_clock_start_s"])
    ok = np.isin(pos["q"], (1, 2))
    v = np.column_stack([pos["v"][:, 0], pos["v"][:, 1], -pos["v"][:, 2]])
    return Reference(
        t=t[ok],
        lat=np.radians(pos["lat"][ok]),
        lon=np.radians(pos["lon"][ok]),
        h=pos["h"][ok],
        v_n=v[ok],
        q=pos["q"][ok],
        fixed=pos["q"][ok] == 1,
    )


def degrade_gnss(
    log: FlightLog,
    ref: Reference,
    *,
    seed: int,
    outages: list[tuple[float, float]],
    rate_hz: float = 1.0,
    sigma_pos: tuple[float, float, float] = (2.0, 2.0, 3.5),
    sigma_vel: tuple[float, float, float] = (0.1, 0.1, 0.15),
) -> FlightLog:
    """The log with its GNSS replaced by single-point-like fixes made from the RTK-fixed ones.

    Fixes: every RTK fixed or float epoch (float: decimetres, far below the added noise) on a
    whole ``1/rate_hz`` grid, white Gaussian noise of
    ``sigma_pos`` (N, E, D metres) and ``sigma_vel`` (m/s) added (seeded), those sigmas
    written as the per-fix 1-sigma, fixes inside the ``outages`` [start, end) removed.
    """
    rng = np.random.default_rng(seed)
    g = log.gnss
    # a 1 Hz grid: the first fix of each 1/rate interval (RTK is at 4 Hz on .x49/.x99 s)
    slot = np.floor(ref.t * rate_hz + 1e-6)
    keep = np.concatenate([[True], slot[1:] != slot[:-1]])
    keep &= (ref.t >= g.t[0] - 1e-6) & (ref.t <= g.t[-1] + 1e-6)
    for a, b in outages:
        keep &= ~((ref.t >= a) & (ref.t < b))
    t = ref.t[keep]
    n = len(t)
    e_p = rng.standard_normal((n, 3)) * np.asarray(sigma_pos)
    e_v = rng.standard_normal((n, 3)) * np.asarray(sigma_vel)
    lat, h = ref.lat[keep], ref.h[keep]
    R_M, R_N = radii(lat)
    lat_n = lat + e_p[:, 0] / (R_M + h)
    lon_n = ref.lon[keep] + e_p[:, 1] / ((R_N + h) * np.cos(lat))
    gnss = GnssData(
        t=t,
        lat_deg=np.degrees(lat_n),
        lon_deg=np.degrees(lon_n),
        alt_m=h - e_p[:, 2],
        v_n=ref.v_n[keep] + e_v,
        sigma_pos=np.tile(np.asarray(sigma_pos, float), (n, 1)),
        sigma_vel=np.tile(np.asarray(sigma_vel, float), (n, 1)),
    )
    man = dataclasses.replace(log.manifest, gnss_rate_hz=rate_hz)
    return dataclasses.replace(log, manifest=man, gnss=gnss)


def antenna_track(t_ep: np.ndarray, nav: np.ndarray, lever_b, t_q: np.ndarray) -> np.ndarray:
    """(lat, lon, h) of the antenna at times ``t_q`` from per-epoch INS states (linear interp)."""
    lever = np.asarray(lever_b, dtype=float)
    C = quat_to_dcm(nav[:, 6:10])
    off = C @ lever  # (E, 3) NED
    lat, lon, h = nav[:, 0], nav[:, 1], nav[:, 2]
    R_M, R_N = radii(lat)
    lat_a = lat + off[:, 0] / (R_M + h)
    lon_a = lon + off[:, 1] / ((R_N + h) * np.cos(lat))
    h_a = h - off[:, 2]
    return np.column_stack([np.interp(t_q, t_ep, x) for x in (lat_a, lon_a, h_a)])


def errors_vs_ref(t_ep, nav, lever_b, ref: Reference, sel) -> np.ndarray:
    """NED error [m] (solution minus RTK reference) at the reference epochs ``ref.t[sel]``."""
    tq = ref.t[sel]
    a = antenna_track(t_ep, nav, lever_b, tq)
    return ned_offset_m(a[:, 0], a[:, 1], a[:, 2], ref.lat[sel], ref.lon[sel], ref.h[sel])


def sigma_at(t_ep, P_diag, tq) -> np.ndarray:
    """Horizontal 1-sigma radius sqrt(P_nn + P_ee) interpolated to ``tq``."""
    s = np.sqrt(np.maximum(P_diag[:, 0], 0) + np.maximum(P_diag[:, 1], 0))
    return np.interp(tq, t_ep, s)


def fmt(x: float | None, nd: int = 2) -> str:
    """Number for a markdown table (— for missing)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if abs(x) >= 1000 or (abs(x) < 10 ** (-nd) and x != 0):
        return f"{x:.{max(1, nd)}e}"
    return f"{x:.{nd}f}"


def table(header: list[str], rows: list[list[str]]) -> str:
    """A markdown table."""
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def pyplot():
    """matplotlib.pyplot with the Agg backend, or None when matplotlib is not installed."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    return plt


def save_fig(fig, figdir: Path, name: str, alt: str, figrel: str = "figures/real") -> str:
    """Save a small PNG and return its markdown image line."""
    import matplotlib.pyplot as plt

    figdir.mkdir(parents=True, exist_ok=True)
    fig.savefig(figdir / name, dpi=90, bbox_inches="tight")
    plt.close(fig)
    return f"![{alt}]({figrel}/{name})"
