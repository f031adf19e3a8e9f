"""``rov sysid``: the equation, the thrust from the codes, and recovery of known coefficients.

The recovery tests fly the SITL (with the real autopilot) through
:func:`autopilot.offline.excitation.make_excitation_log` with a truth vehicle whose fitted
coefficients are perturbed by up to +-20 %, and fit starting from the unperturbed vehicle file.
"""

from __future__ import annotations

import dataclasses
import math
import shutil

import numpy as np
import pytest

from autopilot.cli import main
from autopilot.offline.excitation import make_excitation_log
from autopilot.offline.sysid_log import read_log
from logtools.sysid.fit import SysidResult, fit
from logtools.sysid.regressors import (
    _filter_pair,
    parameter_names,
    parameter_vector,
    perturb_hydrodynamics,
    regressors,
    with_parameters,
)
from logtools.sysid.vehicle_file import write_vehicle_file
from rovcore import UserError
from rovcore.kinematics import R_nb_quat
from rovcore.model import M_RB, Motors, nu_dot, tau_thrusters
from rovcore.params import ParamRegistry
from rovcore.vehicle import Vehicle
from rovlink.endpoint import Endpoint
from rovlink.links import MemoryTransport
from rovlink.protocol import COMP_AUTOPILOT, COMP_BOARD, MOTOR_STOP_CODE, mavlink
from rovlink.tlog import TlogWriter

pytestmark = pytest.mark.slow  # fits the model to generated flights: seconds a test

SEED = 4
TOLERANCE = 0.10  # the issue's: coefficients within 10 % of the truth


@pytest.fixture(scope="module")
def base() -> Vehicle:
    return Vehicle.load()


@pytest.fixture(scope="module")
def truth(base) -> Vehicle:
    return perturb_hydrodynamics(base, 0.2, SEED)


@pytest.fixture(scope="module")
def truth_log(tmp_path_factory, truth):
    """45 s with every DOF excited, ground truth logged."""
    path = tmp_path_factory.mktemp("sysid") / "truth.tlog"
    return make_excitation_log(path, truth, 45.0, seed=SEED, motion="truth")


@pytest.fixture(scope="module")
def estimate_log(tmp_path_factory, truth):
    """60 s flown for an estimate fit: main thruster stopped, heave, pitch, yaw in turn."""
    path = tmp_path_factory.mktemp("sysid") / "estimate.tlog"
    return make_excitation_log(path, truth, 60.0, seed=SEED, motion="estimate")


@pytest.fixture(scope="module")
def truth_fit(base, truth_log):
    return fit(base, [read_log(truth_log)], "truth")


def relative_errors(result: SysidResult, vehicle: Vehicle) -> dict[str, float]:
    theta = parameter_vector(vehicle)
    return {n: abs(result.value[i] / theta[i] - 1) for i, n in enumerate(result.names)
            if result.fitted[i]}


# --- recovery -----------------------------------------------------------------------------------


def test_truth_fit_recovers_every_perturbed_coefficient_within_10_percent(base, truth,
                                                                          truth_fit):
    errors = relative_errors(truth_fit, truth)
    prior_errors = relative_errors(dataclasses.replace(truth_fit, value=truth_fit.prior), truth)
    expected = {n for n in parameter_names(base) if n not in ("K_pdot", "K_pp")}
    assert set(errors) == expected, "every non-zero coefficient is fitted from true motion"
    assert max(prior_errors.values()) > TOLERANCE, "the fit must have had something to find"
    bad = {n: round(e, 3) for n, e in errors.items() if e > TOLERANCE}
    assert not bad, f"coefficients more than 10 % off the truth: {bad}"
    assert all(s.r2 > 0.999 for s in truth_fit.dof), truth_fit.dof


def test_estimate_fit_recovers_heave_pitch_and_yaw_within_10_percent(base, truth,
                                                                     estimate_log):
    # The estimate has no surge speed, so the thrust coefficients must be known (bench test).
    theta = parameter_vector(truth)
    prior = with_parameters(
        base, np.where(np.arange(theta.size) >= 18, theta, parameter_vector(base)), "x")
    result = fit(prior, [read_log(estimate_log)], "estimate")
    errors = relative_errors(result, truth)
    assert set(errors) | set(result.undetermined) == {
        "Z_wdot", "Z_w", "Z_ww", "M_qdot", "M_q", "M_qq", "N_rdot", "N_r", "N_rr"}
    assert len(errors) >= 7, f"too much left undetermined: {result.undetermined}"
    bad = {n: round(e, 3) for n, e in errors.items() if e > TOLERANCE}
    assert not bad, f"coefficients more than 10 % off the truth: {bad}"
    held = ~result.fitted
    np.testing.assert_array_equal(result.value[held], parameter_vector(prior)[held])
    assert [s.dof for s in result.dof] == ["heave", "pitch", "yaw"]


# --- the pieces ---------------------------------------------------------------------------------


def test_regressors_reproduce_the_model(base):
    """y = Phi theta holds exactly for nu_dot from rovcore.model (signs, C_A, thrust, g)."""
    rng = np.random.default_rng(0)
    veh = dataclasses.replace(perturb_hydrodynamics(base, 0.3, 1),
                              added_mass=[-1.0, -40.0, -50.0, -0.05, -6.0, -7.0],
                              quadratic_damping=[-5.0, -170.0, -180.0, -0.1, -20.0, -25.0])
    theta = parameter_vector(veh)
    for _ in range(20):
        nu = rng.normal(0, [0.8, 0.3, 0.3, 0.3, 0.3, 0.3])
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        volts = rng.uniform(-24, 24, veh.n_thrusters)
        u_tilde = volts * np.abs(volts)
        acc = nu_dot(veh, R_nb_quat(q), nu, tau_thrusters(veh, volts))
        y, Phi = regressors(veh, nu[None], R_nb_quat(q)[2][None], u_tilde[None])
        y = y[0] + M_RB(veh) @ acc
        Phi = Phi[0]
        Phi[np.arange(6), np.arange(6)] += acc
        np.testing.assert_allclose(Phi @ theta, y, rtol=1e-9, atol=1e-9)


class _BoardLink:
    """A hand-made tlog of the autopilot's board link, each record stamped by hand."""

    def __init__(self, path) -> None:
        self.now = 0.0
        self.tlog = TlogWriter(path, clock=lambda: self.now)
        self.board = Endpoint(MemoryTransport(), 1, COMP_BOARD, tlog=self.tlog)
        self.pilot = Endpoint(MemoryTransport(), 1, COMP_AUTOPILOT, tlog=self.tlog)
        self.other = Endpoint(MemoryTransport(), 2, COMP_AUTOPILOT, tlog=self.tlog)

    def frame(self, t_s: float, board_s: float, battery, ep: Endpoint | None = None) -> None:
        """The board's analog message and the RAW_IMU that closes its frame."""
        self.now, ep, us = t_s, ep or self.board, int(round(board_s * 1e6))
        ep.send(ep.mav.rov_board_analog_encode(us, [200, 210], 10, list(battery)))
        ep.send(ep.mav.raw_imu_encode(us, 0, 0, -4096, 0, 0, 0, 300, 30, 950))

    def command(self, t_s: float, codes, relays: int, ep: Endpoint | None = None) -> None:
        self.now, ep = t_s, ep or self.pilot
        ep.send(ep.mav.rov_motor_command_encode(0, list(codes), relays, 0))

    def change(self, t_s: float, frame_s: float, seq: int, kind: int, name: str = "",
               value: float = math.nan) -> None:
        """An ROV_CHANGE record, as the node writes into its tlog after the frame at
        ``frame_s`` (board time, s)."""
        self.now, mav = t_s, self.pilot.mav
        self.tlog.write(bytes(mav.rov_change_encode(int(round(frame_s * 1e6)), value, seq, kind,
                                                    name.encode()).pack(mav)))

    def state(self, t_s: float, source: int, depth: float, ep: Endpoint | None = None) -> None:
        self.now, ep = t_s, ep or self.pilot
        ep.send(ep.mav.rov_state_encode(int(t_s * 1e6), source, [1, 0, 0, 0], [0.1, 0.2, 0.3],
                                        [0, 0, depth], [0, 0, 0.05], [0.4, 0, 0.05]))


def test_read_log_steps_the_frame_stepper_on_the_vehicles_board_frames(tmp_path, base):
    """u~ at each board frame is what rovcore.model.Motors gives for the codes sent, a stop
    where the relay is off, the bus of the frame before and the board's frame interval."""
    t0 = 1.7e9
    c1, c2 = [200, 60, 127, 220, 90], [60, 200, 127, 30, 250]
    link = _BoardLink(tmp_path / "tiny.tlog")
    link.frame(t0, 5.00, [800] * 6)  # before any command: stepped, not recorded
    link.state(t0 + 0.001, mavlink.ROV_STATE_TRUTH, 2.0)
    link.command(t0 + 0.002, c1, relays=0b011)  # relay 2 off: zf and zr get a stop
    link.frame(t0 + 0.01, 5.02, [790, 805, 800, 799, 801, 798])  # board dt 0.02 s
    link.command(t0 + 0.012, [255] * 5, 0b111, ep=link.other)  # another vehicle: ignored
    link.state(t0 + 0.013, mavlink.ROV_STATE_TRUTH, 9.0, ep=link.other)  # ignored
    link.now = t0 + 0.014  # the autopilot's pass-through to the GCS: not a board frame
    link.pilot.send(link.pilot.mav.raw_imu_encode(int(7.5e6), 0, 0, 0, 0, 0, 0, 0, 0, 0))
    link.command(t0 + 0.015, c2, relays=0b111)
    link.state(t0 + 0.016, mavlink.ROV_STATE_ESTIMATE, 2.1)
    link.frame(t0 + 0.02, 5.03, [810] * 6)
    link.tlog.close()

    params = ParamRegistry()  # the defaults: a log without change records is read with them
    log = read_log(tmp_path / "tiny.tlog", None, base)
    assert len(log.notes) == 1 and log.notes[0].startswith("no change records")
    per_count = params["ADC_VREF"] / 1023.0 * params["BATT_DIVIDER"]
    ref = Motors(base)
    ref.update([MOTOR_STOP_CODE] * 5, base.v_bus, 0.01)  # the first frame: nothing sent yet
    expected = []
    for codes, bus_counts, dt in (([200, 60, 127, MOTOR_STOP_CODE, MOTOR_STOP_CODE], 800, 0.02),
                                  (c2, 805, 0.01)):
        ref.update(codes, bus_counts * per_count, dt)
        expected.append([v * abs(v) for v in ref.volts])
    np.testing.assert_allclose(log.t_motor, [t0 + 0.01, t0 + 0.02], rtol=0, atol=2e-6)
    np.testing.assert_allclose(log.u_tilde, expected, rtol=1e-12, atol=0)
    assert log.u_tilde[0, 3] == 0.0 and log.u_tilde[0, 4] == 0.0  # relay off: no thrust
    assert np.all(log.u_tilde[1, [0, 1, 3, 4]] != 0.0)  # relay on: the same motors push
    assert log.truth["t"].size == 1 and log.truth["pos_ned"][0, 2] == pytest.approx(2.0)
    assert log.estimate["t"].size == 1 and log.estimate["vel_body"].shape == (1, 3)


def test_read_log_makes_the_logs_parameter_changes_and_the_callers_values_win(tmp_path, base):
    """A change of BATT_DIVIDER logged after a frame scales the bus voltage measured from the
    next frame on, which drives the motors in the frame after; a value the caller gives wins."""
    t0, codes = 1.7e9, [200, 60, 127, 220, 90]
    link = _BoardLink(tmp_path / "changed.tlog")
    link.change(t0, 0.0, 0, mavlink.ROV_CHANGE_START, value=0.0)
    link.frame(t0 + 0.01, 5.00, [800] * 6)
    link.command(t0 + 0.012, codes, 0b111)
    link.frame(t0 + 0.02, 5.01, [800] * 6)
    link.command(t0 + 0.022, codes, 0b111)
    link.change(t0 + 0.023, 5.01, 1, mavlink.ROV_CHANGE_PARAM, "BATT_DIVIDER", 7.5)
    link.frame(t0 + 0.03, 5.02, [800] * 6)
    link.command(t0 + 0.032, codes, 0b111)
    link.frame(t0 + 0.04, 5.03, [800] * 6)
    link.tlog.close()
    defaults = ParamRegistry()

    def expected(dividers):
        ref = Motors(base)
        ref.update([MOTOR_STOP_CODE] * 5, base.v_bus, 0.01)
        out = []
        for divider in dividers:  # the bus the frame before measured
            ref.update(codes, 800 * defaults["ADC_VREF"] / 1023.0 * divider, 0.01)
            out.append([v * abs(v) for v in ref.volts])
        return out

    log = read_log(tmp_path / "changed.tlog", None, base)
    np.testing.assert_allclose(log.u_tilde, expected([6.0, 6.0, 7.5]), rtol=1e-12, atol=0)
    assert log.notes == ["replayed from the log: the start parameters, 1 parameter change"]
    pinned = read_log(tmp_path / "changed.tlog", {"BATT_DIVIDER": 6.0}, base)
    np.testing.assert_allclose(pinned.u_tilde, expected([6.0, 6.0, 6.0]), rtol=1e-12, atol=0)
    assert pinned.notes[-1] == ("the command line wins over the log for BATT_DIVIDER=6 "
                                "(the log: 7.5 at 5.01 s)")


def test_a_parameter_file_is_the_start_and_the_logs_changes_are_made_on_it(tmp_path, base,
                                                                          monkeypatch):
    """rov sysid --params FILE: the file's BATT_DIVIDER in place of the log's start value, the
    logged change made on it where the node made it, and one line that says so."""
    t0, codes = 1.7e9, [200, 60, 127, 220, 90]
    link = _BoardLink(tmp_path / "started.tlog")
    link.change(t0, 0.0, 0, mavlink.ROV_CHANGE_START, value=1.0)
    link.change(t0, 0.0, 1, mavlink.ROV_CHANGE_PARAM, "BATT_DIVIDER", 6.5)
    for k in range(4):
        link.frame(t0 + 0.01 * (k + 1), 5.0 + 0.01 * k, [800] * 6)
        link.command(t0 + 0.01 * (k + 1) + 0.002, codes, 0b111)
        if k == 1:
            link.change(t0 + 0.023, 5.01, 2, mavlink.ROV_CHANGE_PARAM, "BATT_DIVIDER", 7.5)
    link.tlog.close()
    vref = ParamRegistry()["ADC_VREF"]

    def expected(dividers):
        ref = Motors(base)
        ref.update([MOTOR_STOP_CODE] * 5, base.v_bus, 0.01)
        out = []
        for divider in dividers:  # the bus the frame before measured
            ref.update(codes, 800 * vref / 1023.0 * divider, 0.01)
            out.append([v * abs(v) for v in ref.volts])
        return out

    log = read_log(tmp_path / "started.tlog", None, base)
    np.testing.assert_allclose(log.u_tilde, expected([6.5, 6.5, 7.5]), rtol=1e-12, atol=0)
    log = read_log(tmp_path / "started.tlog", None, base, start={"BATT_DIVIDER": 7.0})
    np.testing.assert_allclose(log.u_tilde, expected([7.0, 7.0, 7.5]), rtol=1e-12, atol=0)
    assert log.notes[1:] == ["started from the parameter file, not the log's start, for "
                             "BATT_DIVIDER=7 (the log: 6.5)"]
    # and the command gives read_log the file's values as the start, nothing pinned
    given = []

    def read(path, pinned=None, vehicle=None, start=None):
        given.append((pinned, start))
        raise UserError("enough")

    monkeypatch.setattr("autopilot.offline.sysid_log.read_log", read)
    param_file = tmp_path / "vehicle.param"
    param_file.write_text("BATT_DIVIDER 7\n")
    assert main(["sysid", str(tmp_path / "started.tlog"), "--params", str(param_file)]) == 2
    assert given == [(None, {"BATT_DIVIDER": 7.0})]


def test_read_log_refuses_a_log_without_motor_commands(tmp_path):
    link = _BoardLink(tmp_path / "idle.tlog")
    for k in range(3):
        link.frame(1.7e9 + 0.01 * k, 0.01 * k, [800] * 6)
    link.tlog.close()
    with pytest.raises(UserError, match="no ROV_MOTOR_COMMAND"):
        read_log(tmp_path / "idle.tlog")


def test_hann_filter_differentiates_what_it_smooths():
    """h' * x = h * x_dot up to the sampling; Savitzky-Golay's pair is ten times further off."""
    dt = 0.01
    t = np.arange(0, 10, dt)
    x = np.sin(1.3 * t) + 0.3 * np.sin(7.0 * t)
    x_dot = 1.3 * np.cos(1.3 * t) + 2.1 * np.cos(7.0 * t)
    inner = slice(50, -50)
    mismatch = {}
    for method in ("hann", "savgol"):
        smooth, derivative = _filter_pair(method, 20, dt)
        a, b = derivative(x)[inner], smooth(x_dot)[inner]
        mismatch[method] = np.max(np.abs(a - b)) / np.max(np.abs(b))
    assert mismatch["hann"] < 5e-4
    assert mismatch["savgol"] > 10 * mismatch["hann"]


def test_perturb_hydrodynamics_keeps_what_sysid_takes_as_known(base, truth):
    assert truth.m == base.m and truth.volume == base.volume
    np.testing.assert_array_equal(truth.inertia, base.inertia)
    assert truth.added_mass[3] == 0.0 and truth.quadratic_damping[3] == 0.0
    assert not np.allclose(parameter_vector(truth), parameter_vector(base))


# --- the output file ----------------------------------------------------------------------------


def test_output_file_loads_and_holds_the_fitted_values(tmp_path, truth_fit):
    out = write_vehicle_file(truth_fit, tmp_path / "fitted.toml")
    loaded = Vehicle.load(out)
    np.testing.assert_allclose(parameter_vector(loaded), truth_fit.value, rtol=1e-5)
    text = out.read_text()
    assert "R^2" in text.split("\n\n")[0], "the header gives the fit statistics"
    fitted_lines = [line for line in text.splitlines() if "rov sysid (truth.tlog" in line]
    assert len(fitted_lines) == int(truth_fit.fitted.sum())
    assert all("1-sigma" in line and "was " in line for line in fitted_lines)
    assert "K_pdot = 0.0" in text  # held coefficients keep their line as it was
    assert loaded.m == truth_fit.vehicle.m


# --- the command --------------------------------------------------------------------------------


def test_cli_fits_a_log_and_writes_a_vehicle_file(tmp_path, truth_log, truth, capsys):
    log = tmp_path / "dive.tlog"
    shutil.copy(truth_log, log)
    assert main(["sysid", str(log), "--hold", "X_udot"]) == 0
    out = tmp_path / "dive-sysid.toml"  # the default: beside the log
    fitted = Vehicle.load(out)
    assert fitted.added_mass[0] == Vehicle.load().added_mass[0]  # held
    assert fitted.quadratic_damping[0] == pytest.approx(truth.quadratic_damping[0], rel=0.1)
    printed = capsys.readouterr().out
    assert "truth motion" in printed and "R^2" in printed and f"wrote {out}" in printed


@pytest.mark.parametrize("content", [None, b"", b"\x00" * 100])
def test_cli_refuses_a_missing_or_empty_log_in_one_line(tmp_path, capsys, content):
    log = tmp_path / "dive.tlog"
    if content is not None:
        log.write_bytes(content)
    assert main(["sysid", str(log), "-o", str(tmp_path / "out.toml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rov sysid: ") and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "out.toml").exists()


def test_cli_refuses_an_unknown_coefficient(truth_log, tmp_path, capsys):
    assert main(["sysid", str(truth_log), "--hold", "X_wobble",
                 "-o", str(tmp_path / "o.toml")]) == 2
    assert "X_wobble" in capsys.readouterr().err


def test_cli_carries_on_past_damage_and_a_truncated_tail(tmp_path, truth_log, capsys):
    data = bytearray(truth_log.read_bytes())
    data[len(data) // 3: len(data) // 3 + 500] = bytes(500)  # a corrupt stretch
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(bytes(data[: int(len(data) * 0.8) + 7]))  # killed mid-record
    out = tmp_path / "out.toml"
    assert main(["sysid", str(cut), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "damaged at byte" in printed and "truncated record at the end" in printed
    Vehicle.load(out)
