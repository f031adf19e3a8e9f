"""``rov sysid``: the equation, the thrust from the codes, and recovery of known coefficients.

The recovery tests fly the SITL (with the real autopilot) through
:func:`autopilot.offline.sysid.make_excitation_log` with a truth vehicle whose fitted coefficients
are perturbed by up to +-20 %, and fit starting from the unperturbed vehicle file.
"""

from __future__ import annotations

import dataclasses
import shutil

import numpy as np
import pytest

from autopilot.cli import main
from autopilot.offline import sysid
from rovlink.kinematics import R_nb_quat
from rovlink.model import M_RB, nu_dot, tau_thrusters
from rovlink.vehicle import Vehicle

SEED = 4
TOLERANCE = 0.10  # the issue's: coefficients within 10 % of the truth


@pytest.fixture(scope="module")
def base() -> Vehicle:
    return Vehicle.load()


@pytest.fixture(scope="module")
def truth(base) -> Vehicle:
    return sysid.perturb_hydrodynamics(base, 0.2, SEED)


@pytest.fixture(scope="module")
def truth_log(tmp_path_factory, truth):
    """45 s with every DOF excited, ground truth logged."""
    path = tmp_path_factory.mktemp("sysid") / "truth.tlog"
    return sysid.make_excitation_log(path, truth, 45.0, seed=SEED, motion="truth")


@pytest.fixture(scope="module")
def estimate_log(tmp_path_factory, truth):
    """60 s flown for an estimate fit: main thruster stopped, heave, pitch, yaw in turn."""
    path = tmp_path_factory.mktemp("sysid") / "estimate.tlog"
    return sysid.make_excitation_log(path, truth, 60.0, seed=SEED, motion="estimate")


@pytest.fixture(scope="module")
def truth_fit(base, truth_log):
    return sysid.fit(base, [sysid.read_log(truth_log)], "truth")


def relative_errors(result: sysid.SysidResult, vehicle: Vehicle) -> dict[str, float]:
    theta = sysid.parameter_vector(vehicle)
    return {n: abs(result.value[i] / theta[i] - 1) for i, n in enumerate(result.names)
            if result.fitted[i]}


# --- recovery -----------------------------------------------------------------------------------


def test_truth_fit_recovers_every_perturbed_coefficient_within_10_percent(base, truth,
                                                                          truth_fit):
    errors = relative_errors(truth_fit, truth)
    prior_errors = relative_errors(dataclasses.replace(truth_fit, value=truth_fit.prior), truth)
    expected = {n for n in sysid.parameter_names(base) if n not in ("K_pdot", "K_pp")}
    assert set(errors) == expected, "every non-zero coefficient is fitted from true motion"
    assert max(prior_errors.values()) > TOLERANCE, "the fit must have had something to find"
    bad = {n: round(e, 3) for n, e in errors.items() if e > TOLERANCE}
    assert not bad, f"coefficients more than 10 % off the truth: {bad}"
    assert all(s.r2 > 0.999 for s in truth_fit.dof), truth_fit.dof


def test_estimate_fit_recovers_heave_pitch_and_yaw_within_10_percent(base, truth,
                                                                     estimate_log):
    # The estimate has no surge speed, so the thrust coefficients must be known (bench test).
    theta = sysid.parameter_vector(truth)
    prior = sysid.with_parameters(
        base, np.where(np.arange(theta.size) >= 18, theta, sysid.parameter_vector(base)), "x")
    result = sysid.fit(prior, [sysid.read_log(estimate_log)], "estimate")
    errors = relative_errors(result, truth)
    assert set(errors) | set(result.undetermined) == {
        "Z_wdot", "Z_w", "Z_ww", "M_qdot", "M_q", "M_qq", "N_rdot", "N_r", "N_rr"}
    assert len(errors) >= 7, f"too much left undetermined: {result.undetermined}"
    bad = {n: round(e, 3) for n, e in errors.items() if e > TOLERANCE}
    assert not bad, f"coefficients more than 10 % off the truth: {bad}"
    held = ~result.fitted
    np.testing.assert_array_equal(result.value[held], sysid.parameter_vector(prior)[held])
    assert [s.dof for s in result.dof] == ["heave", "pitch", "yaw"]


# --- the pieces ---------------------------------------------------------------------------------


def test_regressors_reproduce_the_model(base):
    """y = Phi theta holds exactly for nu_dot from rovlink.model (signs, C_A, thrust, g)."""
    rng = np.random.default_rng(0)
    veh = dataclasses.replace(sysid.perturb_hydrodynamics(base, 0.3, 1),
                              added_mass=[-1.0, -40.0, -50.0, -0.05, -6.0, -7.0],
                              quadratic_damping=[-5.0, -170.0, -180.0, -0.1, -20.0, -25.0])
    theta = sysid.parameter_vector(veh)
    for _ in range(20):
        nu = rng.normal(0, [0.8, 0.3, 0.3, 0.3, 0.3, 0.3])
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        volts = rng.uniform(-24, 24, veh.n_thrusters)
        u_tilde = volts * np.abs(volts)
        acc = nu_dot(veh, R_nb_quat(q), nu, tau_thrusters(veh, volts))
        y, Phi = sysid.regressors(veh, nu[None], R_nb_quat(q)[2][None], u_tilde[None])
        y = y[0] + M_RB(veh) @ acc
        Phi = Phi[0]
        Phi[np.arange(6), np.arange(6)] += acc
        np.testing.assert_allclose(Phi @ theta, y, rtol=1e-9, atol=1e-9)


def _log(base, t, codes, relays, bus_v=24.0) -> sysid.LogData:
    empty = {k: np.empty((0, 3)) for k in ("rates", "pos_ned", "vel_ned", "vel_body")}
    empty |= {"t": np.empty(0), "q": np.empty((0, 4))}
    return sysid.LogData("synthetic", np.asarray(t, float), np.asarray(codes, float),
                         np.asarray(relays, int), np.asarray(t, float),
                         np.full(len(t), bus_v), empty, dict(empty))


def test_motor_inputs_follow_the_lag_dead_band_and_relays(base):
    t = np.arange(0, 2, 0.01)
    codes = np.full((t.size, 5), 127.0)
    codes[t >= 0.5, 0] = 255  # T: full forward from 0.5 s
    codes[:, 1] = 127 + base.deadband_codes  # yf: inside the dead band
    codes[:, 3] = 200  # zf: on, but its relay (3) is off
    u_tilde = sysid.motor_inputs(base, _log(base, t, codes, np.full(t.size, 0b011)))
    volts = np.sign(u_tilde) * np.sqrt(np.abs(u_tilde))
    k = int(round((0.5 + base.time_constant) / 0.01))
    assert volts[k, 0] == pytest.approx(24.0 * (1 - np.exp(-1)), rel=1e-6)  # one time constant
    assert volts[-1, 0] == pytest.approx(24.0, rel=1e-4)
    assert np.all(volts[t < 0.5 + 1e-9, 0] == 0.0)  # nothing before the command acts
    assert np.all(volts[:, 1] == 0.0) and np.all(volts[:, 3] == 0.0)


def test_bus_voltage_is_not_biased_by_the_highest_noisy_pack():
    per_count = 5.0 / 1023 * 6
    assert sysid._bus_volts([850, 851, 850, 849, 850, 850], per_count) == pytest.approx(
        850 * per_count)
    assert sysid._bus_volts([850, 850, 850, 850, 850, 700], per_count) == pytest.approx(
        850 * per_count)  # a pack that dropped is left out: the bus is the highest packs


def test_hann_filter_differentiates_what_it_smooths():
    """h' * x = h * x_dot up to the sampling; Savitzky-Golay's pair is ten times further off."""
    dt = 0.01
    t = np.arange(0, 10, dt)
    x = np.sin(1.3 * t) + 0.3 * np.sin(7.0 * t)
    x_dot = 1.3 * np.cos(1.3 * t) + 2.1 * np.cos(7.0 * t)
    inner = slice(50, -50)
    mismatch = {}
    for method in ("hann", "savgol"):
        smooth, derivative = sysid._filter_pair(method, 20, dt)
        a, b = derivative(x)[inner], smooth(x_dot)[inner]
        mismatch[method] = np.max(np.abs(a - b)) / np.max(np.abs(b))
    assert mismatch["hann"] < 5e-4
    assert mismatch["savgol"] > 10 * mismatch["hann"]


def test_perturb_hydrodynamics_keeps_what_sysid_takes_as_known(base, truth):
    assert truth.m == base.m and truth.volume == base.volume
    np.testing.assert_array_equal(truth.inertia, base.inertia)
    assert truth.added_mass[3] == 0.0 and truth.quadratic_damping[3] == 0.0
    assert not np.allclose(sysid.parameter_vector(truth), sysid.parameter_vector(base))


# --- the output file ----------------------------------------------------------------------------


def test_output_file_loads_and_holds_the_fitted_values(tmp_path, truth_fit):
    out = sysid.write_vehicle_file(truth_fit, tmp_path / "fitted.toml")
    loaded = Vehicle.load(out)
    np.testing.assert_allclose(sysid.parameter_vector(loaded), truth_fit.value, rtol=1e-5)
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
