"""Compass calibration from a ground station, as ArduPilot runs it: MAV_CMD_DO_START_MAG_CAL,
MAV_CMD_DO_ACCEPT_MAG_CAL and MAV_CMD_DO_CANCEL_MAG_CAL in, MAG_CAL_PROGRESS and
MAG_CAL_REPORT out (MAVProxy's ``magcal start|accept|cancel``, QGroundControl's compass
calibration, ``rov gcs``'s Setup tab).  It fits the hard iron; the soft iron stays as set.

**Start** (refused while armed, while a level or pressure calibration or a motor test runs):
param1 the compass mask (0 or bit 0: this vehicle has one compass), param2 retry on failure,
param3 autosave, param4 a delay before collecting, s (0..60), param5 autoreboot (accepted and
ignored: the new offsets take effect at once, nothing needs a reboot).  Arming is refused while
it collects; a forced arm cancels it.

**Collecting.**  Each board frame's compass counts, in µT as the estimator converts them but
with nothing removed (:meth:`estimator.convert.CountsConverter.mag_raw`), are kept while the
operator turns the vehicle — at most one a tenth of a second, at most :data:`PER_CELL` in each
*cell* of the vehicle's attitude (the estimate's heading in :data:`HEADINGS` sectors of 30°,
times its pitch in three bands: nose down below -:data:`PITCH_BAND_DEG`, level, nose up above
it), so a vehicle left still does not drown the turns.  A torpedo cannot roll, so the
directions it can show the field are one band of the sphere: the turns asked for are 360° nose
down and 360° nose up (the README's "two or three pitch angles"), and completion_pct counts the
heading sectors of those two bands that hold :data:`FULL_CELL` samples.  MAG_CAL_PROGRESS goes
out at :data:`PROGRESS_HZ` with that percentage, completion_mask the cells (bit k of byte
k // 8, sector k % 12 of band k // 12: nose down, then nose up, then level — this vehicle's
cells, not ArduPilot's geodesic sections) and the direction of the last sample after the hard
iron in use.

**The fit**, once every cell asked for is full: :func:`estimator.calibration.fit_hard_iron` on
the samples with the soft iron in use applied, S·m_raw, on a sphere of radius EKF_MAG_B (the
band alone could not fix a free radius); its centre c is S·h, so h = S⁻¹c.  It fails
(MAG_CAL_FAILED) when the samples do not span enough directions,
(MAG_CAL_FAILED_RESIDUALS_HIGH) when the RMS residual exceeds MAGCAL_FIT_MAX, and
(MAG_CAL_FAILED_OFFSETS) when an offset is outside the range of EKF_MAG_HX/HY/HZ; with retry
it starts collecting again.

**MAG_CAL_REPORT** is ArduPilot's: cal_status, ofs_x/y/z in milligauss with ArduPilot's sign
(its COMPASS_OFS is *added* to the raw field, so ofs = -h × 10 mG/µT), fitness = the RMS
residual in milligauss, diag/offdiag the soft iron in use (not fitted), scale_factor 1 (the
radius is imposed), autosaved.  It goes out at :data:`REPORT_HZ` while a good fit waits for an
accept, and :data:`REPORT_REPEATS` times for one saved or failed.

**Accept** (or autosave) sets EKF_MAG_HX/HY/HZ through :meth:`autopilot.node.Autopilot.
set_param`, as a PARAM_SET would (PARAM_VALUE to every station, kept in the param file);
accepting one already saved is accepted again (MAVProxy accepts every report it sees).
**Cancel** forgets whatever is collected or waiting.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from autopilot.changes import ChangeLog
from autopilot.frame import FrameStepper
from estimator.calibration import HardIronFit, fit_hard_iron
from rovcore.params import ParamRegistry
from rovcore.state import Estimate
from rovlink.endpoint import Endpoint
from rovlink.protocol import mavlink

HEADINGS = 12  #: heading sectors of a band (30° each)
PITCH_BAND_DEG = 10.0  #: nose down below minus this, up above it, else level, deg
BANDS = ("nose down", "nose up", "level")  #: the first two are the ones asked for
PER_CELL = 10  #: samples kept at most per cell
FULL_CELL = 3  #: samples that make a cell count as covered
SAMPLE_PERIOD_S = 0.1  #: at most one sample kept per this, s
MAX_DELAY_S = 60.0  #: the longest param4 delay taken, s
PROGRESS_HZ = 2.0
REPORT_HZ = 1.0
REPORT_REPEATS = 3  #: reports of a saved or failed result
MG_PER_UT = 10.0  #: 1 gauss = 100 µT
HARD_IRON = ("EKF_MAG_HX", "EKF_MAG_HY", "EKF_MAG_HZ")

ACCEPTED, DENIED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED
FAILED, TEMPORARILY_REJECTED = mavlink.MAV_RESULT_FAILED, mavlink.MAV_RESULT_TEMPORARILY_REJECTED
NOT_STARTED, WAITING, RUNNING = (mavlink.MAG_CAL_NOT_STARTED, mavlink.MAG_CAL_WAITING_TO_START,
                                 mavlink.MAG_CAL_RUNNING_STEP_ONE)
SUCCESS = mavlink.MAG_CAL_SUCCESS


@dataclass
class Result:
    """A finished fit: what MAG_CAL_REPORT says about it."""

    status: int  #: MAG_CAL_SUCCESS or one of the MAG_CAL_FAILED*
    hard_iron_uT: tuple[float, float, float]  #: h, EKF_MAG_HX/HY/HZ's sense, µT (NaN: none)
    residual_rms_uT: float  #: NaN when the fit did not run
    why: str = ""  #: for a failure, in words
    saved: bool = False  #: set into the parameters
    reports_left: int = REPORT_REPEATS


class _Running(Protocol):
    running: bool


class CalibrationNode(Protocol):
    """What the compass calibration reads and uses of the node."""

    t_s: float  #: board time of the last frame, s
    armed: bool
    est: Estimate
    stepper: FrameStepper  #: its converter (raw µT) and the estimator's health (aligned)
    params: ParamRegistry
    gcs: Endpoint | None  #: MAG_CAL_PROGRESS and MAG_CAL_REPORT go there
    changes: ChangeLog  #: the tlog's record of an accepted calibration
    motor_test: _Running  #: none while a motor test runs

    @property
    def calibrating(self) -> bool: ...

    def set_param(self, name: str, value: float) -> str: ...

    def statustext(self, text: str, severity: int = ...) -> None: ...


class CompassCalibration:
    """The compass calibration of the node (module docstring).

    Parameters
    ----------
    node : CalibrationNode
        What it reads and uses of the node.
    """

    def __init__(self, node: CalibrationNode) -> None:
        self.node = node
        self.status = NOT_STARTED  #: MAG_CAL_STATUS while collecting, else NOT_STARTED
        self.result: Result | None = None  #: the last fit, until cancelled or started again
        self.attempt = 0
        self.autosave = self.retry = False
        self.samples: dict[int, list[tuple[float, float, float]]] = {}  #: cell → raw µT
        self._start_s = 0.0
        self._last_sample_s = -math.inf
        self._direction = (0.0, 0.0, 0.0)
        self._next_progress_s = self._next_report_s = -math.inf
        #: the commands it answers, for the node's COMMAND_LONG dispatch
        self.commands = {mavlink.MAV_CMD_DO_START_MAG_CAL: self.start,
                         mavlink.MAV_CMD_DO_ACCEPT_MAG_CAL: self.accept,
                         mavlink.MAV_CMD_DO_CANCEL_MAG_CAL: self.cancel}

    @property
    def collecting(self) -> bool:
        """Waiting for its delay or collecting samples."""
        return self.status in (WAITING, RUNNING)

    @property
    def completion_pct(self) -> float:
        """Share of the cells asked for that are covered, %."""
        asked = range(2 * HEADINGS)  # the nose-down and nose-up bands
        full = sum(len(self.samples.get(c, ())) >= FULL_CELL for c in asked)
        return 100.0 * full / len(asked)

    # ---- commands ------------------------------------------------------------------------

    def start(self, msg) -> tuple[int, str]:
        """MAV_CMD_DO_START_MAG_CAL; return (MAV_RESULT, reason for a refusal)."""
        node = self.node
        mask, retry, autosave, delay_s, reboot = (msg.param1, msg.param2, msg.param3,
                                                  msg.param4, msg.param5)
        if not math.isfinite(reboot) or reboot not in (0.0, 1.0):
            return DENIED, "compass cal: autoreboot (param5) is 0 or 1"
        if not _one_compass(mask):
            return DENIED, f"compass cal: no compass in mask {mask:g}; use 0 or 1"
        if retry not in (0.0, 1.0) or autosave not in (0.0, 1.0):
            return DENIED, "compass cal: retry, autosave are 0 or 1"
        if not 0.0 <= delay_s <= MAX_DELAY_S:
            return DENIED, f"compass cal: delay {delay_s:g} s not in 0..60 s"
        if node.armed:
            return DENIED, "compass cal: disarm first"
        if (node.calibrating and not self.collecting) or node.motor_test.running:
            return TEMPORARILY_REJECTED, "compass cal: wait for the other test to end"
        self.retry, self.autosave, self.attempt = retry == 1.0, autosave == 1.0, 1
        self._begin(delay_s)
        node.statustext("compass cal: turn 360 deg nose down, then nose up",
                        mavlink.MAV_SEVERITY_NOTICE)
        return ACCEPTED, ""

    def accept(self, msg) -> tuple[int, str]:
        """MAV_CMD_DO_ACCEPT_MAG_CAL: set the offsets of a good fit into the parameters."""
        if not _one_compass(msg.param1):
            return DENIED, f"compass cal: no compass in mask {msg.param1:g}; use 0 or 1"
        result = self.result
        if result is None or self.collecting:
            return FAILED, "compass cal: nothing to accept yet"
        if result.status != SUCCESS:
            return FAILED, "compass cal failed: nothing to accept"
        if result.saved:
            return ACCEPTED, ""  # already in the parameters (autosaved, or accepted before)
        if self.node.armed:
            return DENIED, "compass cal: disarm to accept"
        problem = self._save(result)
        return (FAILED, problem) if problem else (ACCEPTED, "")

    def cancel(self, msg) -> tuple[int, str]:
        """MAV_CMD_DO_CANCEL_MAG_CAL: forget what is collected or waiting for an accept."""
        if not _one_compass(msg.param1):
            return DENIED, f"compass cal: no compass in mask {msg.param1:g}; use 0 or 1"
        if self.collecting or (self.result is not None and not self.result.saved):
            self.node.statustext("compass cal cancelled", mavlink.MAV_SEVERITY_NOTICE)
        self.status, self.result = NOT_STARTED, None
        self.samples.clear()
        return ACCEPTED, ""

    # ---- every frame ---------------------------------------------------------------------

    def step(self, mag_counts) -> None:
        """One board frame: take its compass counts while collecting, fit when the turns are
        done, and send what is due (call it after the frame was stepped)."""
        node = self.node
        if self.collecting and node.armed:  # only a forced arm gets here
            self.status = NOT_STARTED
            node.statustext("compass cal cancelled: armed", mavlink.MAV_SEVERITY_WARNING)
        if self.status == WAITING and node.t_s >= self._start_s:
            self.status = RUNNING
        if self.status == RUNNING:
            self._collect(mag_counts)
            if self.completion_pct >= 100.0:
                self._finish()
        if node.gcs:
            self._send_due()

    def _collect(self, mag_counts) -> None:
        node = self.node
        if node.t_s - self._last_sample_s < SAMPLE_PERIOD_S:
            return
        raw = node.stepper.ekf.convert.mag_raw(mag_counts)
        est = node.est
        if raw[0] != raw[0] or not node.stepper.health.aligned or not (
                math.isfinite(est.yaw_rad) and math.isfinite(est.pitch_rad)):
            return  # a saturated compass, or no attitude yet to say where the vehicle points
        pitch_deg = math.degrees(est.pitch_rad)
        band = 0 if pitch_deg < -PITCH_BAND_DEG else (1 if pitch_deg > PITCH_BAND_DEG else 2)
        sector = int((math.degrees(est.yaw_rad) % 360.0) // (360.0 / HEADINGS)) % HEADINGS
        cell = self.samples.setdefault(band * HEADINGS + sector, [])
        if len(cell) >= PER_CELL:
            return
        cell.append(raw)
        self._last_sample_s = node.t_s
        h = [node.params[n] for n in HARD_IRON]
        d = [raw[i] - h[i] for i in range(3)]
        norm = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) or 1.0
        self._direction = (d[0] / norm, d[1] / norm, d[2] / norm)

    def _finish(self) -> None:
        node = self.node
        result = self.fit()
        self.status, self.result = NOT_STARTED, result
        self._next_report_s = -math.inf
        if result.status != SUCCESS:
            if self.retry:
                self.attempt += 1
                node.statustext(f"compass cal failed, again: {result.why}"[:50],
                                mavlink.MAV_SEVERITY_WARNING)
                self._begin(0.0)
                self.result = None
                return
            node.statustext(f"compass cal failed: {result.why}"[:50],
                            mavlink.MAV_SEVERITY_WARNING)
            return
        hx, hy, hz = result.hard_iron_uT
        node.statustext(f"compass cal: h {hx:.1f} {hy:.1f} {hz:.1f} uT, fit "
                        f"{result.residual_rms_uT:.2f} uT", mavlink.MAV_SEVERITY_INFO)
        if self.autosave:
            self._save(result)

    def fit(self) -> Result:
        """The hard iron of the samples kept (module docstring), as a :class:`Result`."""
        p = self.node.params
        raw = np.array([s for cell in self.samples.values() for s in cell], dtype=float)
        soft = _soft_iron(p)
        try:
            fit: HardIronFit = fit_hard_iron(raw @ soft.T, field_uT=p["EKF_MAG_B"])
        except ValueError as e:
            return Result(mavlink.MAG_CAL_FAILED, (math.nan,) * 3, math.nan, str(e))
        h = tuple(float(v) for v in np.linalg.solve(soft, fit.hard_iron_uT))
        rms = fit.residual_rms_uT
        if rms > p["MAGCAL_FIT_MAX"]:
            return Result(mavlink.MAG_CAL_FAILED_RESIDUALS_HIGH, h, rms,
                          f"residual {rms:.2f} uT > MAGCAL_FIT_MAX")
        for name, v in zip(HARD_IRON, h, strict=True):
            d = p.defs[name]
            if not d.min <= v <= d.max:
                return Result(mavlink.MAG_CAL_FAILED_OFFSETS, h, rms,
                              f"{name}={v:.0f} uT out of range")
        return Result(SUCCESS, h, rms)

    # ---- helpers -------------------------------------------------------------------------

    def _begin(self, delay_s: float) -> None:
        node = self.node
        self.status = WAITING if delay_s > 0 else RUNNING
        self._start_s = node.t_s + delay_s
        self.result = None
        self.samples.clear()
        self._last_sample_s = -math.inf
        self._next_progress_s = -math.inf

    def _save(self, result: Result) -> str:
        """Set the offsets into the parameters; return why not, or ""."""
        node = self.node
        node.changes.compass_accepted(result.residual_rms_uT)  # the offsets' PARAM records follow
        problems = [p for p in (node.set_param(n, v) for n, v in
                                zip(HARD_IRON, result.hard_iron_uT, strict=True)) if p]
        if problems:
            node.statustext(f"compass cal refused: {problems[0]}"[:50],
                            mavlink.MAV_SEVERITY_WARNING)
            return problems[0]
        result.saved, result.reports_left = True, REPORT_REPEATS
        self._next_report_s = -math.inf
        hx, hy, hz = result.hard_iron_uT
        node.statustext(f"calibrated: EKF_MAG_H = {hx:.2f} {hy:.2f} {hz:.2f} uT",
                        mavlink.MAV_SEVERITY_INFO)
        return ""

    def _send_due(self) -> None:
        node = self.node
        t, gcs = node.t_s, node.gcs
        if self.collecting and t >= self._next_progress_s:
            self._next_progress_s = t + 1.0 / PROGRESS_HZ
            mask = [0] * 10
            for cell, kept in self.samples.items():
                if len(kept) >= FULL_CELL:
                    mask[cell // 8] |= 1 << (cell % 8)
            gcs.send(gcs.mav.mag_cal_progress_encode(
                0, 1, self.status, self.attempt, int(self.completion_pct), mask,
                *self._direction))
        r = self.result
        if r is None or t < self._next_report_s:
            return
        waiting = r.status == SUCCESS and not r.saved
        if not waiting:
            if r.reports_left <= 0:
                return
            r.reports_left -= 1
        self._next_report_s = t + 1.0 / REPORT_HZ
        gcs.send(self.report_message())

    def report_message(self):
        """The MAG_CAL_REPORT of :attr:`result` (ArduPilot's units and signs)."""
        r, p, mav = self.result, self.node.params, self.node.gcs.mav
        ofs = [-v * MG_PER_UT for v in r.hard_iron_uT]  # ArduPilot adds its offsets
        return mav.mag_cal_report_encode(
            0, 1, r.status, int(r.saved), r.residual_rms_uT * MG_PER_UT, *ofs,
            p["EKF_MAG_SXX"], p["EKF_MAG_SYY"], p["EKF_MAG_SZZ"],
            p["EKF_MAG_SXY"], p["EKF_MAG_SXZ"], p["EKF_MAG_SYZ"],
            0.0, mavlink.MAV_SENSOR_ROTATION_NONE, mavlink.MAV_SENSOR_ROTATION_NONE, 1.0)


def _one_compass(mask: float) -> bool:
    """Whether a compass mask names this vehicle's one compass: 0 (all) or exactly bit 0."""
    return mask in (0.0, 1.0)


def _soft_iron(p) -> np.ndarray:
    """The soft-iron matrix in use, S (m = S (raw - h))."""
    sxy, sxz, syz = p["EKF_MAG_SXY"], p["EKF_MAG_SXZ"], p["EKF_MAG_SYZ"]
    return np.array([[p["EKF_MAG_SXX"], sxy, sxz], [sxy, p["EKF_MAG_SYY"], syz],
                     [sxz, syz, p["EKF_MAG_SZZ"]]])
