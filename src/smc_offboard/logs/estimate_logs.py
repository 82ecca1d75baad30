"""The estimate and the simulator's ground truth of one log, for ``smc-log estimate``
(statistics in :mod:`smc_offboard.logs.estimate_error`).

The estimate is what the project's readers already take from the log (paper frames): PX4's
vehicle_local_position, vehicle_attitude, vehicle_angular_velocity; ArduPilot's XKF1 core 0 and
ANG / ATT. The truth, converted through :mod:`smc_offboard.logs.frames_np`:

* PX4 SIH: vehicle_local_position_groundtruth (x, y, z, vx, vy, vz NED),
  vehicle_attitude_groundtruth (``q`` FRD -> NED), vehicle_angular_velocity_groundtruth
  (``xyz`` FRD) when logged;
* ArduPilot SITL: SIM2 (PN, PE, PD, VN, VE, VD, NED) and SIM (Roll, Pitch, Yaw in deg, NED);
  SITL logs no true body rates.

Both are put on the log's time (the readers' ``t``) through the series' boot clock. The window
is the longest OFFBOARD / GUIDED segment (``offboard``), the longest armed interval (``armed``)
or the whole log (``all``), less :data:`TRIM_S` at each end.

The estimate's self-inconsistency (:func:`~smc_offboard.logs.estimate_error.inconsistency`)
takes the estimated position and velocity alone, over the same window.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from smc_offboard.logs import estimate_error as ee
from smc_offboard.logs import frames_np, segments
from smc_offboard.logs.dataflash import _Index
from smc_offboard.logs.evaluate import load
from smc_offboard.logs.reader import RawLog

#: Cut from each end of the window (s): the mode switch itself.
TRIM_S = 0.5
SEGMENTS = ("offboard", "armed", "all")
PX4_TRUTH = ("vehicle_local_position_groundtruth", "vehicle_attitude_groundtruth",
             "vehicle_angular_velocity_groundtruth")
ArrayPair = ee.Pair


class NoGroundTruth(Exception):
    """The log holds no simulator ground truth (one line naming the file)."""


@dataclass
class EstimateInputs:
    """One log's estimate / truth pairs per quantity, its windows and its GPS samples."""

    path: Path
    format: str
    firmware: str | None
    pairs: dict[str, ArrayPair]
    sources: dict[str, str]
    windows: dict[str, tuple[float, float] | None]
    gps_t: np.ndarray | None = None
    gps_source: str | None = None
    missing: list[str] = field(default_factory=list)


def _cols(d: dict[str, np.ndarray], keys: tuple[str, ...]) -> np.ndarray:
    return np.column_stack([np.asarray(d[k], float) for k in keys])


def _series(raw: RawLog, kind: str, keys: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    s = raw.series.get(kind)
    if s is None or not len(s):
        return np.zeros(0), np.zeros((0, len(keys)))
    return s.t, np.column_stack([s.cols[k] for k in keys])


def _boot_offset(raw: RawLog) -> float:
    """``boot_s - t`` of the log's series (one constant per log)."""
    for s in raw.series.values():
        if len(s):
            return float(s.boot_s[0] - s.t[0])
    return 0.0


def _px4_truth(path: Path, off: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    from pyulog import ULog

    with contextlib.redirect_stdout(io.StringIO()):
        u = ULog(str(path), message_name_filter_list=list(PX4_TRUTH))
    ds = {d.name: d.data for d in u.data_list if d.multi_id == 0 and len(d.data["timestamp"])}
    out = {}
    if PX4_TRUTH[0] in ds:
        d = ds[PX4_TRUTH[0]]
        t = d["timestamp"] * 1e-6 - off
        out["pos"] = (t, np.column_stack(frames_np.ned_to_enu(*(_cols(d, tuple("xyz")).T))))
        out["vel"] = (t, np.column_stack(frames_np.ned_to_enu(
            *(_cols(d, ("vx", "vy", "vz")).T))))
    if PX4_TRUTH[1] in ds:
        d = ds[PX4_TRUTH[1]]
        q = tuple(np.asarray(d[f"q[{i}]"], float) for i in range(4))
        out["att"] = (d["timestamp"] * 1e-6 - off,
                      np.column_stack(frames_np.euler_enu_from_quat_ned(q)))  # type: ignore
    if PX4_TRUTH[2] in ds:
        d = ds[PX4_TRUTH[2]]
        out["rate"] = (d["timestamp"] * 1e-6 - off, np.column_stack(frames_np.frd_to_flu(
            *(_cols(d, ("xyz[0]", "xyz[1]", "xyz[2]")).T))))
    return out


def _dataflash_truth(path: Path, off: float) -> tuple[
        dict[str, tuple[np.ndarray, np.ndarray]], np.ndarray | None]:
    """SIM2 / SIM truth and the first GPS instance's times."""
    ix = _Index(path, None)
    try:
        sim2, sim, gps = ix.decode("SIM2"), ix.decode("SIM"), ix.decode("GPS")
    finally:
        ix.close()
    out = {}
    if sim2 is not None:
        t = sim2["TimeUS"] * 1e-6 - off
        out["pos"] = (t, np.column_stack(frames_np.ned_to_enu(*_cols(sim2, ("PN", "PE",
                                                                          "PD")).T)))
        out["vel"] = (t, np.column_stack(frames_np.ned_to_enu(*_cols(sim2, ("VN", "VE",
                                                                          "VD")).T)))
    if sim is not None:
        rpy = np.radians(_cols(sim, ("Roll", "Pitch", "Yaw")))
        out["att"] = (sim["TimeUS"] * 1e-6 - off,
                      np.column_stack(frames_np.euler_ned_to_enu(*rpy.T)))
    gps_t = None
    if gps is not None:
        first = gps["I"] == 0 if "I" in gps else np.ones(len(gps["TimeUS"]), bool)
        gps_t = gps["TimeUS"][first] * 1e-6 - off
    return out, gps_t


def _windows(raw: RawLog) -> dict[str, tuple[float, float] | None]:
    v = segments.find_vehicle(raw.heartbeats)
    spans = {"offboard": segments.offboard_segments(raw, v) if v else [],
             "armed": segments.armed_intervals(raw, v) if v else []}
    out: dict[str, tuple[float, float] | None] = {"all": (TRIM_S, raw.duration_s - TRIM_S)}
    for k, ss in spans.items():
        best = max(ss, key=lambda s: s.duration_s, default=None)
        out[k] = (None if best is None or best.duration_s <= 2 * TRIM_S
                  else (best.t0_s + TRIM_S, best.t1_s - TRIM_S))
    return out


_ESTIMATES = {"pos": ("local_position", ("x", "y", "z")),
              "vel": ("local_position", ("vx", "vy", "vz")),
              "att": ("attitude", ("phi", "theta", "psi")),
              "rate": ("body_rates", ("p", "q", "r"))}
_TRUTH_NAMES = {"ulog": {"pos": PX4_TRUTH[0], "vel": PX4_TRUTH[0], "att": PX4_TRUTH[1],
                         "rate": PX4_TRUTH[2]},
                "dataflash": {"pos": "SIM2", "vel": "SIM2", "att": "SIM"}}


def read_inputs(path: Path) -> EstimateInputs:
    """The estimate / truth pairs of a PX4 ULog or an ArduPilot DataFlash log; raises
    :class:`~smc_offboard.logs.evaluate.Unreadable` for an unreadable file and
    :class:`NoGroundTruth` for a log without truth."""
    raw = load(path)
    off = _boot_offset(raw)
    gps_t: np.ndarray | None = None
    gps_source: str | None = None
    if raw.format == "ulog":
        truth = _px4_truth(path, off)
        gps_source = next((k for k in ("vehicle_gps_position", "sensor_gps")
                           if k in raw.msg_times), None)
        gps_t = raw.msg_times.get(gps_source) if gps_source else None
    elif raw.format == "dataflash":
        truth, gps_t = _dataflash_truth(path, off)
        gps_source = "GPS" if gps_t is not None else None
    else:
        raise NoGroundTruth(f"{path}: no ground truth: a {raw.format} holds the estimate only "
                            "(a PX4 SIH ULog or an ArduPilot SITL DataFlash log has the truth)")
    pairs, sources, missing = {}, {}, []
    for q, (kind, keys) in _ESTIMATES.items():
        t_est, est = _series(raw, kind, keys)
        ok = np.all(np.isfinite(est), axis=1) if len(est) else np.zeros(0, bool)
        if q not in truth or ok.sum() < 2:
            missing.append(q)
            continue
        t_tru, tru = truth[q]
        good = np.all(np.isfinite(tru), axis=1)
        pairs[q] = (t_est[ok], est[ok], t_tru[good], tru[good])
        sources[q] = f"{raw.names.get(kind, kind)} vs {_TRUTH_NAMES[raw.format].get(q)}"
    if not pairs:
        want = " / ".join(PX4_TRUTH[:2]) if raw.format == "ulog" else "SIM2 / SIM"
        raise NoGroundTruth(f"{path}: no ground truth (no {want} with an estimate to compare)")
    return EstimateInputs(path, raw.format, raw.firmware, pairs, sources, _windows(raw),
                          gps_t, gps_source, missing)


class NoWindow(Exception):
    """The asked segment is not in the log, or the vehicle never flew in it."""


def flight_window(inputs: EstimateInputs, segment: str) -> tuple[float, float]:
    """The asked window; for ``offboard`` and ``armed`` only while airborne (take-off and
    landing left out: the ground offset is measured on its own)."""
    w = inputs.windows.get(segment)
    if w is None:
        raise NoWindow(f"{inputs.path}: no {segment} segment in the log (try --segment all)")
    if segment != "all" and "pos" in inputs.pairs:
        t_tru, tru = inputs.pairs["pos"][2:]
        air = ee.airborne_span(t_tru, tru[:, 2])
        if air is None or min(w[1], air[1]) <= max(w[0], air[0]):
            raise NoWindow(f"{inputs.path}: the vehicle did not fly in its {segment} segment")
        w = (max(w[0], air[0]), min(w[1], air[1]))
    return w


def estimate_report(inputs: EstimateInputs, segment: str = "offboard") -> dict[str, object]:
    """Every figure of ``smc-log estimate`` for one log (JSON-ready)."""
    window = flight_window(inputs, segment)
    measured = ee.measure(inputs.pairs, window)
    axes = {q: {"dt_s": dt, "source": inputs.sources[q],
                **{ax: a.as_dict() for ax, a in zip(ee.AXES[q], errs)}}
            for q, (errs, dt) in measured.items()}
    ground = None
    if "pos" in inputs.pairs:
        t_est, est, t_tru, tru = inputs.pairs["pos"]
        span = ee.ground_span(t_tru, tru[:, 2])
        off = ee.ground_offset(span, t_est, est, t_tru, tru) if span else None
        if off is not None and span is not None:
            ground = {"span_s": list(span), "offset_enu_m": off, "z_origin_offset_m": off[2]}
    inc = None
    if "pos" in inputs.pairs and "vel" in inputs.pairs:
        (t_p, p), (t_v, v) = inputs.pairs["pos"][:2], inputs.pairs["vel"][:2]
        inc = ee.inconsistency(window, t_p, p, t_v, v)
    gps = None
    if inputs.gps_t is not None:
        n = int(np.count_nonzero((inputs.gps_t >= window[0]) & (inputs.gps_t <= window[1])))
        gps = {"source": inputs.gps_source, "rate_hz": n / (window[1] - window[0])}
    return {"log": str(inputs.path), "log_format": inputs.format, "firmware": inputs.firmware,
            "segment": segment, "window_s": list(window), "axes": axes,
            "inconsistency_mean_m_s": None if inc is None else inc.mean,
            "inconsistency_std_m_s": None if inc is None else inc.std,
            "inconsistency": None if inc is None else {
                "source": inputs.sources["pos"].split(" vs ")[0], "dt_s": inc.dt_s,
                "moving_average_s": inc.window_s, "samples": inc.samples},
            "ground": ground,
            "gps": gps, "not_measured": {q: "no ground truth or estimate of it in the log"
                                         for q in inputs.missing},
            "conditions": {"estimate": ee.schema_values({q: v[0] for q, v in
                                                         measured.items()})}}


#: The replayed error's sample interval (s): the truth's attitude and body rates are logged at
#: 100 Hz (SIH), its position at 50 Hz.
REPLAY_DT_S = 0.01
REPLAY_HEADER = ("t_s,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s,roll_rad,pitch_rad,yaw_rad,"
                 "p_rad_s,q_rad_s,r_rad_s")


def replay_series(inputs: EstimateInputs, dt_s: float = REPLAY_DT_S) -> np.ndarray:
    """The flight's ``estimate - truth`` (n, 13: time, ENU position, velocity, roll / pitch /
    yaw, FLU body rates) on a uniform grid of ``dt_s``, for ``estimate.replay``: from the
    take-off (the true height first 0.1 m above its first value, time 0) to the end of the
    OFFBOARD / GUIDED segment or of the flight, whichever is first. The position is less its
    ground offset (the frame's: GPS against truth in x, y, the z origin), which moves the
    frame and not the tracking; :class:`NoWindow` without a take-off inside the segment."""
    if not {"pos", "vel", "att", "rate"} <= set(inputs.pairs):
        raise NoGroundTruth(f"{inputs.path}: no replay without the truth of all of "
                            f"position, velocity, attitude and body rates")
    w = inputs.windows.get("offboard")
    t_est, est, t_tru, tru = inputs.pairs["pos"]
    span = ee.ground_span(t_tru, tru[:, 2])
    air = ee.airborne_span(t_tru, tru[:, 2], climb_m=0.1, settle_s=0.0)
    if w is None or span is None or air is None or not w[0] - TRIM_S <= air[0] < w[1]:
        raise NoWindow(f"{inputs.path}: no take-off inside the offboard segment to replay from")
    window = (air[0], min(w[1] + TRIM_S, air[1]))
    ground = np.asarray(ee.ground_offset(span, t_est, est, t_tru, tru))
    cols = []
    for q in ("pos", "vel", "att", "rate"):
        e, _ = ee.error_on_grid(window, *inputs.pairs[q], angle=q == "att", dt=dt_s)
        cols.append(e - ground if q == "pos" else e)
    n = min(len(c) for c in cols)
    return np.column_stack([np.arange(n) * dt_s, *(c[:n] for c in cols)])


def write_replay(inputs: EstimateInputs, out: Path) -> Path:
    """:func:`replay_series` as CSV (gzip when ``out`` ends in .gz), its source in the header."""
    np.savetxt(out, replay_series(inputs), fmt="%.6g", delimiter=",",
               header=f"estimate - truth of {inputs.path.name} (smc-log estimate, "
                      f"estimate_logs.replay_series)\n{REPLAY_HEADER}")
    return out
